#ifndef DN_COMMANDS_H
#define DN_COMMANDS_H
/* Each returns the process exit status: 0 ok, 2 bad input, 1 other failure. */
int cmd_train(int argc, char **argv);
int cmd_render(int argc, char **argv);
int cmd_info(int argc, char **argv);
#endif
