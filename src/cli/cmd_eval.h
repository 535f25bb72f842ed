/* `deblur-nerf eval A_DIR B_DIR`: metrics of the images of B_DIR (rendered)
 * against those of A_DIR (ground truth), paired by sorted file name. */
#ifndef DN_CMD_EVAL_H
#define DN_CMD_EVAL_H

/* Takes the program's argv (argv[1] == "eval", then A_DIR B_DIR); argv
 * starting at "eval" (argv[0] == "eval") works too. Prints one row per pair
 * (name, PSNR, SSIM, LPIPS "n/a") and the mean, as the published
 * compute_img_metric computes them. Returns the exit status: 0 ok, 2 bad
 * input (usage, unreadable directory or image, different counts or sizes). */
int cmd_eval(int argc, char **argv);

#endif
