if(TARGET topos_server AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
  add_executable(topos-server main.cc)
  target_link_libraries(topos-server PRIVATE topos_server)
endif()
