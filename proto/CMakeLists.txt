# proto/topos/v1/*.proto -> build/proto/topos/v1/*.pb.{h,cc}; included as
# "topos/v1/<name>.pb.h". Files named *_service.proto also get gRPC stubs in
# topos_grpc, so the core (messages only) never links gRPC.
file(GLOB TOPOS_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/topos/v1/*.proto)
file(GLOB TOPOS_SERVICE_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/topos/v1/*_service.proto)

add_library(topos_proto STATIC ${TOPOS_PROTOS})
add_library(topos::proto ALIAS topos_proto)
target_link_libraries(topos_proto PUBLIC protobuf::libprotobuf)
target_include_directories(topos_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_compile_options(topos_proto PRIVATE -Wno-error)
protobuf_generate(TARGET topos_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})

if(TOPOS_SERVICE_PROTOS)
  add_library(topos_grpc STATIC ${TOPOS_SERVICE_PROTOS})
  add_library(topos::grpc ALIAS topos_grpc)
  target_link_libraries(topos_grpc PUBLIC topos_proto gRPC::grpc++)
  target_include_directories(topos_grpc SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
  target_compile_options(topos_grpc PRIVATE -Wno-error)
  protobuf_generate(TARGET topos_grpc LANGUAGE grpc
    GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
    PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
    IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
    PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
endif()
