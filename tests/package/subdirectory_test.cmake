# Configures, builds and runs tests/package/subdirectory, which takes compasscal in by add_subdirectory.
# The library is built with only the layers the consumer links (EXCLUDE_FROM_ALL), apps off, in
# COMPASSCAL_BINARY_DIR: a sibling of the main build tree, so that its compiles, seen from their folders, name
# the same relative paths as the main build's, and a compiler cache with CCACHE_BASEDIR set finds them.
file(REMOVE_RECURSE ${WORK_DIR} ${COMPASSCAL_BINARY_DIR})
set(args -S ${SOURCE_DIR}/tests/package/subdirectory -B ${WORK_DIR}
         -DCOMPASSCAL_SOURCE_DIR=${SOURCE_DIR} -DCOMPASSCAL_BINARY_DIR=${COMPASSCAL_BINARY_DIR}
         -DCOMPASSCAL_BUILD_APPS=OFF
         -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DEXPECTED_BUILD_TYPE=${CMAKE_BUILD_TYPE}
         -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE})
if(CXX_LAUNCHER)
  list(APPEND args -DCMAKE_CXX_COMPILER_LAUNCHER=${CXX_LAUNCHER})
endif()
execute_process(COMMAND ${CMAKE_COMMAND} ${args} RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "configuring the subdirectory consumer failed: ${rc}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR} --target consumer -j 2 RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "building the subdirectory consumer failed: ${rc}")
endif()
if(NOT EXISTS ${WORK_DIR}/my-bin/consumer)
  message(FATAL_ERROR "the consumer is not in the parent's output directory (compasscal overrode it)")
endif()
execute_process(COMMAND ${WORK_DIR}/my-bin/consumer RESULT_VARIABLE rc OUTPUT_VARIABLE out)
if(rc OR NOT out MATCHES "heading_deg=")
  message(FATAL_ERROR "the consumer failed: ${rc}: ${out}")
endif()
file(REMOVE_RECURSE ${COMPASSCAL_BINARY_DIR})
