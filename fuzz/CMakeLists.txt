# Fuzz targets, one per parser (docs/ARCHITECTURE.md, sections 2 and 8). Each fuzz_<name>.cc
# defines LLVMFuzzerTestOneInput; corpus/<name>/ holds its committed seeds.
#
# GRCPOSE_BUILD_FUZZ=ON (clang only, see the root CMakeLists.txt): fuzz_<name> linked with
#   -fsanitize=fuzzer,address,undefined, all built by the target grcpose_fuzz; run them with
#   scripts/fuzz.sh.
# Otherwise, with GRCPOSE_BUILD_TESTS: fuzz_<name>_replay, the same source with replay_main.cc
#   (every corpus file plus a fixed number of deterministic mutations), registered as the CTest
#   test Fuzz.SmokeRuns.<name>, so the normal (gcc) suite re-checks every target cheaply.

set(GRCPOSE_FUZZ_TARGETS ply obj png16 image npy results_csv bop_scene ycb_pose similarity_json)
set(GRCPOSE_FUZZ_DEPS_ply grcpose_mesh)
set(GRCPOSE_FUZZ_DEPS_obj grcpose_mesh)
set(GRCPOSE_FUZZ_DEPS_similarity_json grcpose_mesh)
set(GRCPOSE_FUZZ_SMOKE_MUTATIONS 3000 CACHE STRING "Mutated inputs per target in Fuzz.SmokeRuns")

if(GRCPOSE_BUILD_FUZZ)
  add_custom_target(grcpose_fuzz)
endif()
foreach(name IN LISTS GRCPOSE_FUZZ_TARGETS)
  set(deps ${GRCPOSE_FUZZ_DEPS_${name}})
  if(NOT deps)
    set(deps grcpose_io)
  endif()
  if(GRCPOSE_BUILD_FUZZ)
    add_executable(fuzz_${name} fuzz_${name}.cc)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    set(exe fuzz_${name})
    add_dependencies(grcpose_fuzz fuzz_${name})
  elseif(GRCPOSE_BUILD_TESTS)
    add_executable(fuzz_${name}_replay fuzz_${name}.cc replay_main.cc)
    set(exe fuzz_${name}_replay)
    add_test(NAME Fuzz.SmokeRuns.${name}
             COMMAND fuzz_${name}_replay -mutations=${GRCPOSE_FUZZ_SMOKE_MUTATIONS}
                     ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(Fuzz.SmokeRuns.${name} PROPERTIES TIMEOUT 300)
  else()
    continue()
  endif()
  target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${exe} PRIVATE ${deps})
endforeach()
