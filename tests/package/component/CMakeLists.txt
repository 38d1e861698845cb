# A consumer of one component of the installed package (tests/package/consumer_test.cmake): with COMPONENT
# core or io, find_package(compasscal COMPONENTS <it>) and a program that links compasscal::<it> alone. The
# test configures it with the packages that the component must not need disabled
# (CMAKE_DISABLE_FIND_PACKAGE_<name>), so that the package config's looking for one of them fails it.
cmake_minimum_required(VERSION 3.25)
project(compasscal_component_consumer LANGUAGES CXX)
find_package(compasscal 0.1 REQUIRED COMPONENTS ${COMPONENT})
# The component and the layers below it, and no other.
set(expected core)
if(COMPONENT STREQUAL "io")
  list(APPEND expected io)
endif()
foreach(layer core io sim calibration evaluation results report station)
  if(layer IN_LIST expected AND NOT TARGET compasscal::${layer})
    message(FATAL_ERROR "find_package(compasscal COMPONENTS ${COMPONENT}) gave no compasscal::${layer}")
  elseif(NOT layer IN_LIST expected AND TARGET compasscal::${layer})
    message(FATAL_ERROR "find_package(compasscal COMPONENTS ${COMPONENT}) defined compasscal::${layer}")
  endif()
endforeach()
if(TARGET compasscal::compasscal)
  message(FATAL_ERROR "find_package(compasscal COMPONENTS ${COMPONENT}) defined compasscal::compasscal")
endif()
add_executable(consumer ${COMPONENT}.cpp)
target_link_libraries(consumer PRIVATE compasscal::${COMPONENT})
