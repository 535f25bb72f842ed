cmake_minimum_required(VERSION 3.18)
project(deblur_nerf C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O3")

# -march=native when the compiler takes it (chosen at configure time), else portable.
option(DN_NATIVE "Tune for the build machine (-march=native)" ON)
include(CheckCCompilerFlag)
check_c_compiler_flag(-march=native DN_HAS_MARCH_NATIVE)
if(DN_NATIVE AND DN_HAS_MARCH_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter -D_POSIX_C_SOURCE=200809L)

find_package(OpenMP REQUIRED COMPONENTS C)
find_path(CBLAS_INCLUDE_DIR cblas.h
  PATHS /usr/include/x86_64-linux-gnu/openblas-openmp /usr/include/aarch64-linux-gnu/openblas-openmp
        /usr/include/openblas /usr/include)
find_library(OPENBLAS_LIB NAMES openblas
  PATHS /usr/lib/x86_64-linux-gnu/openblas-openmp /usr/lib/aarch64-linux-gnu/openblas-openmp)
find_path(STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb)
find_library(STB_LIB NAMES stb)
find_path(CJSON_INCLUDE_DIR cJSON.h PATH_SUFFIXES cjson)
find_library(CJSON_LIB NAMES cjson)
foreach(v CBLAS_INCLUDE_DIR OPENBLAS_LIB STB_INCLUDE_DIR STB_LIB CJSON_INCLUDE_DIR CJSON_LIB)
  if(NOT ${v})
    message(FATAL_ERROR "${v} not found: run scripts/install_deps.sh")
  endif()
endforeach()

# Sources that do not depend on the numeric type.
set(DN_COMMON_SRC
  src/core/err.c src/core/rng.c src/core/cmp.c src/core/clock.c src/core/interrupt.c
  src/io/npy.c src/io/read_file.c src/io/image.c src/io/config.c src/io/video.c src/io/colormap.c
  src/data/llff.c src/io/colmap_model.c src/data/colmap_to_llff.c src/data/blender.c
  src/data/scene_folder.c src/data/llff_images.c src/data/poses_bounds_file.c src/data/colmap_scene.c
  src/data/colmap_pipeline.c src/data/colmap_video.c src/data/poses_compare.c src/io/video_frames.c src/io/find_program.c
  src/eval/metrics.c src/eval/shift.c src/eval/blur.c src/eval/image_list.c src/report/report.c)
# Adam's loop vectorises only when sqrt need not set errno (src/train/adam.c).
set_source_files_properties(src/train/adam.c PROPERTIES COMPILE_OPTIONS -fno-math-errno)
# Numeric sources: compiled as float (the program) and as double (tests).
file(GLOB DN_REAL_SRC CONFIGURE_DEPENDS
  src/core/gemm.c src/core/params.c src/core/mem.c src/core/runtime.c src/core/vexp.c
  src/model/*.c src/render/*.c src/train/*.c)

add_library(dn_common STATIC ${DN_COMMON_SRC})
target_include_directories(dn_common PUBLIC ${STB_INCLUDE_DIR} ${CJSON_INCLUDE_DIR} ${CBLAS_INCLUDE_DIR})
target_link_libraries(dn_common PUBLIC ${STB_LIB} ${CJSON_LIB} OpenMP::OpenMP_C m)

add_library(dn32 STATIC ${DN_REAL_SRC})
target_compile_definitions(dn32 PUBLIC DN_REAL=float)
target_link_libraries(dn32 PUBLIC dn_common ${OPENBLAS_LIB})
# glibc's vector exp (libmvec, part of libc6) for src/core/vexp.c
find_library(MVEC_LIB mvec)
if(MVEC_LIB)
  target_compile_definitions(dn32 PRIVATE DN_HAVE_MVEC=1)
  target_link_libraries(dn32 PUBLIC ${MVEC_LIB})
endif()

add_library(dn64 STATIC ${DN_REAL_SRC})
target_compile_definitions(dn64 PUBLIC DN_REAL=double DN_REAL_IS_DOUBLE=1)
target_link_libraries(dn64 PUBLIC dn_common ${OPENBLAS_LIB})

file(GLOB DN_CLI_SRC CONFIGURE_DEPENDS src/cli/*.c)
if(DN_CLI_SRC)
  add_executable(deblur-nerf ${DN_CLI_SRC})
  target_link_libraries(deblur-nerf PRIVATE dn32)
endif()

enable_testing()
add_subdirectory(tests)
add_subdirectory(bench)
