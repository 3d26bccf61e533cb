# fuzz/<name>_fuzzer.cc: libFuzzer targets (LLVMFuzzerTestOneInput). Seeds are
# in fuzz/corpus/<name>/, inputs that once crashed in fuzz/regressions/<name>/.
#
# TOPOS_FUZZ=ON (clang, `make fuzz`): every target links libFuzzer and the
# whole build is instrumented with ASan+UBSan; binaries in bin/fuzz/, all
# built by the `fuzzers` target.
# Otherwise each target links fuzz/replay_main.cc instead, and ctest replays
# its seeds and regressions through it (fuzz_replay_<name>), so a target
# never rots and a fixed crash stays fixed in every build (the ASan one too).
file(GLOB fuzz_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cc)
if(NOT fuzz_srcs OR NOT TARGET topos_server)
  return()
endif()
add_custom_target(fuzzers)
foreach(src ${fuzz_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE topos_server)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin/fuzz)
  add_dependencies(fuzzers ${name})
  if(TOPOS_FUZZ)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cc)
    add_test(NAME fuzz_replay_${name}
             COMMAND ${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
                     ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    set_tests_properties(fuzz_replay_${name} PROPERTIES LABELS fuzz TIMEOUT 300)
  endif()
endforeach()

if(NOT TOPOS_FUZZ)
  add_executable(topos-fuzz-seeds seeds_main.cc)
  target_link_libraries(topos-fuzz-seeds PRIVATE topos_server)
endif()
