if(TARGET topos_client AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
  add_executable(topos-client main.cc)
  target_link_libraries(topos-client PRIVATE topos_client)
endif()
