cmake_minimum_required(VERSION 3.25)
project(topos VERSION 0.1.0 LANGUAGES CXX)

# ---- Options ---------------------------------------------------------------
option(TOPOS_WERROR "Treat warnings as errors" ON)
option(TOPOS_ASAN "Build with AddressSanitizer" OFF)
option(TOPOS_UBSAN "Build with UndefinedBehaviorSanitizer" OFF)
option(TOPOS_TSAN "Build with ThreadSanitizer" OFF)
# libFuzzer build (clang only, `make fuzz`): everything instrumented for
# coverage with ASan+UBSan, fuzz/ targets linked with libFuzzer.
option(TOPOS_FUZZ "Build the fuzz targets with libFuzzer" OFF)
set(TOPOS_MARCH "native" CACHE STRING "-march value (empty for the compiler default)")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra)
if(TOPOS_WERROR)
  add_compile_options(-Werror)
endif()
if(TOPOS_MARCH)
  add_compile_options(-march=${TOPOS_MARCH})
endif()
if(TOPOS_ASAN)
  add_compile_options(-fsanitize=address -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address)
endif()
if(TOPOS_UBSAN)
  add_compile_options(-fsanitize=undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=undefined)
endif()
if(TOPOS_TSAN)
  add_compile_options(-fsanitize=thread)
  add_link_options(-fsanitize=thread)
endif()
if(TOPOS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TOPOS_FUZZ needs clang (make fuzz sets CMAKE_CXX_COMPILER=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- Dependencies (Debian 12 packages, see scripts/bootstrap.sh) -----------
find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio features2d objdetect)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(RocksDB CONFIG REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(GTest CONFIG REQUIRED)
find_package(benchmark CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)  # the bench tools' flags (header-only)
find_package(OpenSSL REQUIRED)  # libcrypto: token hashes (server/credentials.h)

find_path(LIBSVM_INCLUDE_DIR svm.h PATH_SUFFIXES libsvm REQUIRED)
find_library(LIBSVM_LIBRARY NAMES svm REQUIRED)
add_library(libsvm::libsvm UNKNOWN IMPORTED)
set_target_properties(libsvm::libsvm PROPERTIES IMPORTED_LOCATION "${LIBSVM_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${LIBSVM_INCLUDE_DIR}")

# Where the evaluation data lives (tests skip visibly when it is absent).
set(TOPOS_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Evaluation data folder")

# topos_library(<name> <folder> DEPS ...): one library per top-level folder,
# from every .cc in it except main.cc / *_main.cc. Skipped while empty.
function(topos_library name folder)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${folder}/*.cc)
  list(FILTER srcs EXCLUDE REGEX "(/main\\.cc|_main\\.cc)$")
  if(NOT srcs)
    return()
  endif()
  add_library(${name} STATIC ${srcs})
  add_library(topos::${folder} ALIAS ${name})
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()

add_subdirectory(proto)
# base: plumbing every layer may use (status macros, field errors, version,
# allocator tuning); no OpenCV, Eigen or RocksDB.
topos_library(topos_base base
  PUBLIC_DEPS absl::status absl::statusor absl::strings absl::synchronization)
topos_library(topos_core core
  PUBLIC_DEPS topos_base topos_proto ${OpenCV_LIBS} Eigen3::Eigen
  PRIVATE_DEPS libsvm::libsvm)
# ResizeArea equals cv::resize bit for bit only with OpenCV's separate
# roundings of products and sums (core/area_resize.h).
set_source_files_properties(core/area_resize.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# storage knows records as bytes: it needs the protos and base, not core.
topos_library(topos_storage storage
  PUBLIC_DEPS topos_base topos_proto RocksDB::rocksdb-shared)
if(TARGET topos_grpc)
  set(_server_deps topos_grpc gRPC::grpc++ gRPC::grpc++_reflection prometheus-cpp::pull prometheus-cpp::core
    OpenSSL::Crypto)
  if(TARGET topos_storage)
    list(APPEND _server_deps topos_storage)
  endif()
  topos_library(topos_server server PUBLIC_DEPS topos_core ${_server_deps})
  topos_library(topos_client client PUBLIC_DEPS topos_core topos_grpc gRPC::grpc++)
endif()
add_subdirectory(bench)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(deploy)

enable_testing()
add_subdirectory(tests)
add_subdirectory(fuzz)
