# SPDX-License-Identifier: BSD-3-Clause
# Builds and runs tests/cmake/consumer against cmoe. Arguments (-D): MODE (find_package or
# add_subdirectory), CMOE_SOURCE, WORK (scratch directory), CXX (compiler).
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

function(run)
  execute_process(COMMAND ${ARGN} WORKING_DIRECTORY ${WORK} RESULT_VARIABLE rc
                  OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()

set(consumer_args -S ${CMOE_SOURCE}/tests/cmake/consumer -B ${WORK}/consumer
    -DCMAKE_CXX_COMPILER=${CXX} -DCMOE_CONSUMER_MODE=${MODE})
# (no build type: -O0, the consumer checks packaging, not speed)
if(MODE STREQUAL "find_package")
  # install cmoe into a private prefix, then find it there
  run(${CMAKE_COMMAND} -S ${CMOE_SOURCE} -B ${WORK}/cmoe-build -DCMAKE_CXX_COMPILER=${CXX}
      -DCMOE_BUILD_TESTS=OFF -DCMOE_BUILD_BENCH=OFF -DCMOE_BUILD_EXAMPLES=OFF
      -DCMOE_BUILD_TOOLS=OFF -DCMAKE_INSTALL_PREFIX=${WORK}/prefix)
  run(${CMAKE_COMMAND} --install ${WORK}/cmoe-build)
  if(NOT EXISTS ${WORK}/prefix/share/cmake/cmoe/cmoeConfigVersion.cmake)
    message(FATAL_ERROR "install did not produce cmoeConfigVersion.cmake")
  endif()
  run(${CMAKE_COMMAND} ${consumer_args} -DCMAKE_PREFIX_PATH=${WORK}/prefix)
else()
  run(${CMAKE_COMMAND} ${consumer_args} -DCMOE_SOURCE_DIR=${CMOE_SOURCE})
endif()
run(${CMAKE_COMMAND} --build ${WORK}/consumer)
run(${WORK}/consumer/consumer)
