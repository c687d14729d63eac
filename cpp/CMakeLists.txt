# The compiled servo core, forcer._core (C++17, nanobind). Built by scikit-build-core from
# pyproject.toml: `pip install -e .` compiles it. Eigen and Pinocchio come from the cmeel
# wheels in the build environment. Only rigid_body.cpp includes Pinocchio, and it links
# libpinocchio_default (the double-precision algorithms, instantiated once in the library),
# which the runtime's pin wheel ships at the same version under site-packages/cmeel.prefix.
cmake_minimum_required(VERSION 3.18)
project(forcer_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# the cmeel prefix (Pinocchio, Boost and Eigen headers) of the build environment
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import pathlib, sys; print(next(str(p / 'cmeel.prefix') for p in map(pathlib.Path, sys.path) if (p / 'cmeel.prefix' / 'include' / 'pinocchio').is_dir()))"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE CMEEL_PREFIX RESULT_VARIABLE found)
if(NOT found EQUAL 0)
  message(FATAL_ERROR "no cmeel.prefix with Pinocchio headers on the build Python's path "
                      "(the build requirements install libpinocchio and cmeel-eigen)")
endif()
message(STATUS "cmeel prefix: ${CMEEL_PREFIX}")

# MuJoCo's headers from the mujoco wheel of the build environment (its version pinned to the
# runtime's in pyproject.toml); mj_step is looked up at run time in the library the mujoco
# module has loaded (forcer.coordinator.chunk binds it), so nothing of MuJoCo is linked
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import importlib.util, pathlib; print(pathlib.Path(next(iter(importlib.util.find_spec('mujoco').submodule_search_locations))) / 'include')"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE MUJOCO_INCLUDE RESULT_VARIABLE found)
if(NOT found EQUAL 0 OR NOT EXISTS "${MUJOCO_INCLUDE}/mujoco/mujoco.h")
  message(FATAL_ERROR "no MuJoCo headers in the build environment's mujoco wheel")
endif()
message(STATUS "MuJoCo headers: ${MUJOCO_INCLUDE}")

# The module cache: a module built from the same sources, compiler, build type and build
# requirements is reused instead of compiled again. pip builds each install in a fresh
# environment, so without it `pip install -e ".[test]"` after `pip install -e .` would compile
# everything a second time (every header path changes). The cache sits in the build folder.
file(GLOB_RECURSE module_inputs "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp"
     "${CMAKE_CURRENT_SOURCE_DIR}/*.hpp")
list(APPEND module_inputs "${CMAKE_CURRENT_SOURCE_DIR}/exports.map"
     "${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt")
list(SORT module_inputs)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import importlib.metadata as m; print(' '.join(f'{d}={m.version(d)}' for d in ('nanobind', 'libpinocchio', 'cmeel-eigen', 'cmeel-boost', 'mujoco-core')))"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE build_requirements)
set(module_key "${build_requirements} ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} "
               "${CMAKE_BUILD_TYPE} ${CMAKE_CXX_FLAGS} ${Python_SOABI}")
foreach(input IN LISTS module_inputs)
  file(SHA256 "${input}" digest)
  string(APPEND module_key " ${digest}")
endforeach()
string(SHA256 module_key "${module_key}")
set(MODULE_CACHE "${CMAKE_BINARY_DIR}/module-cache/${module_key}")
file(GLOB cached_module "${MODULE_CACHE}/_core*.so")

if(cached_module)
  message(STATUS "forcer._core: reusing ${cached_module} (the same sources and build "
                 "requirements; delete ${CMAKE_BINARY_DIR}/module-cache to compile again)")
  install(FILES ${cached_module} DESTINATION forcer
          PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE
                      WORLD_READ WORLD_EXECUTE)
else()
  # coordinator/: the servo cycle and its loop; sensing/: the JR3 device; hardware/sim/: the
  # simulated arm's devices (the Python arm and the compiled loop both run them)
  nanobind_add_module(_core NB_STATIC NOMINSIZE coordinator/cycle.cpp
                      coordinator/six_dof.cpp coordinator/chunk.cpp coordinator/rigid_body.cpp
                      sensing/jr3.cpp hardware/sim/arm.cpp bindings.cpp allocation_count.cpp)
  target_include_directories(_core PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  set(PINOCCHIO_LIBRARY "${CMEEL_PREFIX}/lib/libpinocchio_default.so")
  if(NOT EXISTS "${PINOCCHIO_LIBRARY}")
    message(FATAL_ERROR "no ${PINOCCHIO_LIBRARY} (the libpinocchio build requirement)")
  endif()
  target_link_libraries(_core PRIVATE ${CMAKE_DL_LIBS} "${PINOCCHIO_LIBRARY}")
  target_include_directories(_core SYSTEM PRIVATE "${CMEEL_PREFIX}/include/eigen3")
  # the Pinocchio and Boost headers and the defines its CMake package sets on
  # pinocchio::pinocchio_default, for the one file that includes them
  set_source_files_properties(coordinator/rigid_body.cpp PROPERTIES
    INCLUDE_DIRECTORIES "${CMEEL_PREFIX}/include"
    COMPILE_DEFINITIONS "BOOST_MPL_LIMIT_LIST_SIZE=30;BOOST_MPL_LIMIT_VECTOR_SIZE=30;BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS;BOOST_FUSION_INVOKE_MAX_ARITY=12;PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION")
  set_source_files_properties(hardware/sim/arm.cpp PROPERTIES
    INCLUDE_DIRECTORIES "${MUJOCO_INCLUDE}")
  # installed as site-packages/forcer/_core*.so beside site-packages/cmeel.prefix
  set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib"
                                         BUILD_WITH_INSTALL_RPATH ON)
  # the module's own files compile one at a time (Ninja): rigid_body.cpp parses Pinocchio
  # (1.0 GB) and six_dof.cpp Eigen's eigensolver (0.75 GB), too much memory side by side;
  # nanobind's files compile beside them on the other core
  set_property(GLOBAL APPEND PROPERTY JOB_POOLS forcer_core=1)
  set_target_properties(_core PROPERTIES JOB_POOL_COMPILE forcer_core)
  target_link_options(_core PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
  set_target_properties(_core PROPERTIES LINK_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/exports.map")
  # into the cache once built (copied, then renamed: never a half-written module there)
  add_custom_command(TARGET _core POST_BUILD
    COMMAND "${CMAKE_COMMAND}" -E make_directory "${MODULE_CACHE}"
    COMMAND "${CMAKE_COMMAND}" -E copy "$<TARGET_FILE:_core>" "${MODULE_CACHE}/partial"
    COMMAND "${CMAKE_COMMAND}" -E rename "${MODULE_CACHE}/partial"
            "${MODULE_CACHE}/$<TARGET_FILE_NAME:_core>")
  install(TARGETS _core LIBRARY DESTINATION forcer)
endif()
