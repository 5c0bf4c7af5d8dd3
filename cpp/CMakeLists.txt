cmake_minimum_required(VERSION 3.18)
project(muslin LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Portable default: AVX2+FMA. -march=native binaries built on AVX-512 hosts crash elsewhere.
set(MUSLIN_MARCH "x86-64-v3" CACHE STRING "Value passed to -march (e.g. native, x86-64-v3, x86-64)")

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
find_package(OpenMP REQUIRED)

# Eigen and METIS come from PyPI (cmeel-eigen, cmeel-metis); ask cmeel where its prefix is.
execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
                OUTPUT_VARIABLE MUSLIN_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE MUSLIN_CMEEL_RESULT ERROR_QUIET)
if(MUSLIN_CMEEL_RESULT EQUAL 0 AND MUSLIN_CMEEL_PREFIX)
  string(REPLACE ":" ";" MUSLIN_CMEEL_PREFIX_LIST "${MUSLIN_CMEEL_PREFIX}")
  list(APPEND CMAKE_PREFIX_PATH ${MUSLIN_CMEEL_PREFIX_LIST})
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_path(METIS_INCLUDE_DIR metis.h REQUIRED)
find_library(METIS_LIBRARY metis REQUIRED)
find_library(GKLIB_LIBRARY GKlib)
get_filename_component(METIS_LIBRARY_DIR "${METIS_LIBRARY}" DIRECTORY)

file(GLOB_RECURSE MUSLIN_ENGINE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/muslin/*.cpp")
add_library(muslin_engine STATIC ${MUSLIN_ENGINE_SOURCES})
target_include_directories(muslin_engine PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_include_directories(muslin_engine PRIVATE "${METIS_INCLUDE_DIR}")
target_link_libraries(muslin_engine PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)
# Eigen's own OpenMP loops (large products) would be a second way into libgomp, outside
# parallel_for's thread budget and its fork guard (common/parallel.cpp).
target_compile_definitions(muslin_engine PUBLIC EIGEN_DONT_PARALLELIZE)
target_link_libraries(muslin_engine PRIVATE "${METIS_LIBRARY}")
target_compile_options(muslin_engine PRIVATE -O3 -march=${MUSLIN_MARCH} -Wall -Wextra)

file(GLOB MUSLIN_BINDING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp")
pybind11_add_module(_engine ${MUSLIN_BINDING_SOURCES})
target_link_libraries(_engine PRIVATE muslin_engine)
target_compile_options(_engine PRIVATE -O3 -march=${MUSLIN_MARCH})
# cmeel's libmetis has a broken RUNPATH and cannot find libGKlib by itself: link GKlib explicitly,
# and point the module at cmeel's lib folder (installed beside site-packages/muslin, or the build venv).
if(GKLIB_LIBRARY)
  target_link_libraries(_engine PRIVATE -Wl,--no-as-needed "${GKLIB_LIBRARY}" -Wl,--as-needed)
endif()
set_target_properties(_engine PROPERTIES
  INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib;${METIS_LIBRARY_DIR}"
  BUILD_RPATH "${METIS_LIBRARY_DIR}")
install(TARGETS _engine LIBRARY DESTINATION muslin)
