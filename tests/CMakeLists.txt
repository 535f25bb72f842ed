# Each test is a plain executable. Tests named test64_* link the double build
# (float64 golden cases, finite differences); test32_* the float build.
set(DN_GOLDEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/golden)
file(GLOB T64 CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test64_*.c)
file(GLOB T32 CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test32_*.c)
foreach(src ${T64})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} testutil.c)
  target_link_libraries(${name} PRIVATE dn64)
  target_compile_definitions(${name} PRIVATE DN_GOLDEN_DIR="${DN_GOLDEN_DIR}" DN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()
foreach(src ${T32})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} testutil.c)
  target_link_libraries(${name} PRIVATE dn32)
  target_compile_definitions(${name} PRIVATE DN_GOLDEN_DIR="${DN_GOLDEN_DIR}" DN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()
# The C tests' OpenMP threads sleep at barriers instead of spinning (the program
# sets the same for itself, src/core/runtime.c): beside other work a spinning
# thread holds the core its partner needs (test64_step_fd ran for over 20
# minutes beside three training runs before it was stopped). Results do not
# depend on it.
foreach(src ${T64} ${T32})
  get_filename_component(name ${src} NAME_WE)
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")
endforeach()
# Command-line tests (shell scripts run against the built binary).
file(GLOB TSH CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli_*.sh)
foreach(src ${TSH})
  get_filename_component(name ${src} NAME_WE)
  add_test(NAME ${name} COMMAND bash ${src} $<TARGET_FILE:deblur-nerf> ${PROJECT_SOURCE_DIR}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  # exit 77: an optional tool (colmap, ffmpeg, chromium, blender) is not installed
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
