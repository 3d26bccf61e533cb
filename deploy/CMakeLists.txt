# deploy/: topos-health-probe, the gRPC health probe the container image's
# HEALTHCHECK runs. It reaches the server as every client does, through the
# client library's channel (client/channel_security.h: TLS, client
# certificate, token) and the library's grpc.health.v1 stubs
# (client/CMakeLists.txt). topos_health_proto: the same stubs for tests/.
if(NOT TARGET topos_grpc)
  return()
endif()
find_file(TOPOS_HEALTH_PROTO grpc/health/v1/health.proto PATHS /usr/share/grpc-proto NO_DEFAULT_PATH)
if(NOT TOPOS_HEALTH_PROTO)
  message(WARNING "grpc-proto's health.proto not found: topos-health-probe is not built")
  return()
endif()

set(_health_out ${CMAKE_CURRENT_BINARY_DIR}/health-proto)
set(_health_srcs ${_health_out}/grpc/health/v1/health.pb.cc ${_health_out}/grpc/health/v1/health.grpc.pb.cc)
add_custom_command(
  OUTPUT ${_health_srcs} ${_health_out}/grpc/health/v1/health.pb.h
         ${_health_out}/grpc/health/v1/health.grpc.pb.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_health_out}
  COMMAND protobuf::protoc --proto_path=/usr/share/grpc-proto --cpp_out=${_health_out}
          --grpc_out=${_health_out} --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
          grpc/health/v1/health.proto
  DEPENDS ${TOPOS_HEALTH_PROTO}
  COMMENT "Generating grpc.health.v1 stubs")
add_library(topos_health_proto STATIC ${_health_srcs})
target_link_libraries(topos_health_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf)
target_include_directories(topos_health_proto SYSTEM PUBLIC ${_health_out})
target_compile_options(topos_health_proto PRIVATE -Wno-error)

if(TARGET topos_client)
  add_executable(topos-health-probe health_probe_main.cc)
  target_link_libraries(topos-health-probe PRIVATE topos_client CLI11::CLI11)
endif()
