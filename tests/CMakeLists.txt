# tests/<folder>/*_test.cc -> one GoogleTest executable each, named
# <folder>_<file>, linked against every Topos library that exists plus
# tests/support (data paths, temp dirs). Other .cc files in tests/<folder>/
# (reference implementations, fixtures) join topos_testing.
include(GoogleTest)

file(GLOB testing_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*.cc)
list(FILTER testing_srcs EXCLUDE REGEX "_test\\.cc$")
list(FILTER testing_srcs EXCLUDE REGEX "/ros/")
set(_libs topos_core)
foreach(t topos_bench topos_storage topos_server topos_client topos_grpc topos_health_proto)
  if(TARGET ${t})
    list(APPEND _libs ${t})
  endif()
endforeach()
add_library(topos_testing STATIC ${testing_srcs})
target_include_directories(topos_testing PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(topos_testing PUBLIC ${_libs} GTest::gmock)
target_compile_definitions(topos_testing PUBLIC
  TOPOS_DATA_DIR="${TOPOS_DATA_DIR}"
  TOPOS_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  TOPOS_BINARY_DIR="${CMAKE_BINARY_DIR}")

file(GLOB test_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*_test.cc)
# tests/ros needs ROS 1 (below).
list(FILTER test_srcs EXCLUDE REGEX "/ros/")
foreach(src ${test_srcs})
  get_filename_component(name ${src} NAME_WE)
  get_filename_component(dir ${src} DIRECTORY)
  get_filename_component(folder ${dir} NAME)
  set(target ${folder}_${name})
  add_executable(${target} ${src})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_link_libraries(${target} PRIVATE topos_testing GTest::gmock_main)
  # The folder is the label: `ctest -L '^(server|storage)$'` (make tsan).
  set(_labels ${folder})
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS "${_labels}")
endforeach()

# tests/deploy/*_test.{py,sh}: the deployment checks (deploy/), against real
# processes (Prometheus, nginx, podman). Label "deploy"; exit code 77 means
# a tool is missing and the test is reported as skipped.
file(GLOB deploy_scripts CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/deploy/*_test.py
     ${CMAKE_CURRENT_SOURCE_DIR}/deploy/*_test.sh)
foreach(script ${deploy_scripts})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME deploy_${name} COMMAND ${script} ${CMAKE_BINARY_DIR})
  set_tests_properties(deploy_${name} PROPERTIES LABELS deploy SKIP_RETURN_CODE 77 TIMEOUT 900)
endforeach()

# The `topos` Python module (client/python) against a real server, with
# Debian's python3 (pyenv's python3 does not see python3-grpcio).
if(TARGET topos_python AND EXISTS /usr/bin/python3)
  add_test(NAME python_topos_client
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/test_topos_client.py)
  set_tests_properties(python_topos_client PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;TOPOS_BINARY_DIR=${CMAKE_BINARY_DIR}"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# The ROS bridge round trip (roscore, topos-server, two bridge nodes), when
# ROS 1 is installed (client/ros/CMakeLists.txt).
if(TARGET topos_ros)
  add_executable(ros_ros_bridge_test ${CMAKE_CURRENT_SOURCE_DIR}/ros/ros_bridge_test.cc)
  set_target_properties(ros_ros_bridge_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests
                        CXX_STANDARD 17)  # ROS 1 headers, as client/ros
  target_link_libraries(ros_ros_bridge_test PRIVATE topos_testing topos_ros GTest::gmock_main)
  add_dependencies(ros_ros_bridge_test topos_ros_bridge)
  gtest_discover_tests(ros_ros_bridge_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endif()

# clang's thread-safety analysis over every file that takes a lock: the
# ABSL_GUARDED_BY annotations are checked, not comments
# (scripts/check-thread-safety.py; also `make thread-safety`).
add_test(NAME thread_safety_check
  COMMAND python3 ${CMAKE_SOURCE_DIR}/scripts/check-thread-safety.py ${CMAKE_BINARY_DIR})
set_tests_properties(thread_safety_check PROPERTIES TIMEOUT 900)
