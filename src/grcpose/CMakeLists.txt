# One library per module, listed bottom-up. A module appears here once its folder has sources.
foreach(module core geometry mesh render io solvers refine features track nn eval synth)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
