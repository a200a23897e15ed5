cmake_minimum_required(VERSION 3.25)
project(lsm VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(LSM_NATIVE "Build with -march=native (benchmark variant; not portable)" OFF)
option(LSM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LSM_BUILD_BENCH "Build the benchmarks" ON)
option(LSM_BUILD_PYTHON "Build the Python module (pybind11, Debian's /usr/bin/python3)" ON)
option(LSM_LONG_TESTS "Also register the long sweeps (ctest label long, minutes each; ctest -L long runs them)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(LSM_NATIVE)
  # No fused multiply-adds contracted from separate ones: the native build then rounds exactly as
  # the portable one (with them the lattice generator's rows overlap by 1e-14 and check.overlap stops).
  add_compile_options(-march=native -ffp-contract=off)
  add_compile_definitions(LSM_NATIVE_BUILD)
endif()

find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Threads of the stepper loops (Debian libgomp); results are the same for any thread count.
find_package(OpenMP REQUIRED COMPONENTS CXX)

# Version and commit go into every summary.json (provenance).
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE LSM_GIT_COMMIT
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT LSM_GIT_COMMIT)
  set(LSM_GIT_COMMIT "unknown")
endif()
configure_file(src/lsm/version.hpp.in ${CMAKE_BINARY_DIR}/generated/lsm/version.hpp @ONLY)

file(GLOB_RECURSE LSM_CORE_SOURCES CONFIGURE_DEPENDS src/lsm/*.cpp)
# The MPI layer (src/lsm/parallel/mpi_*.cpp) is its own library, built only when MPI is found; the
# decomposition geometry and the exact sum stay in the core, so the serial build tests them.
list(FILTER LSM_CORE_SOURCES EXCLUDE REGEX "/parallel/mpi_[^/]*\\.cpp$")
add_library(lsm_core STATIC ${LSM_CORE_SOURCES})
# The bond kernels of every SIMD width give the scalar code's bits only without contracted
# multiply-adds (their AVX-512 target has FMA even in the portable build).
set_source_files_properties(src/lsm/stepper/bond_kernels.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# (the DEM's passes add on one thread what the threads made, or make and add in one loop: no fused
# multiply-add may join a product to its sum in one of the two ways)
set_source_files_properties(src/lsm/dem/dem_forces.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_include_directories(lsm_core PUBLIC src ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(lsm_core PUBLIC fmt::fmt tomlplusplus::tomlplusplus Eigen3::Eigen OpenMP::OpenMP_CXX)
target_compile_definitions(lsm_core PUBLIC TOML_HEADER_ONLY=0 TOML_SHARED_LIB=1
  LSM_BUILD_TYPE="${CMAKE_BUILD_TYPE}")

# MPI domain decomposition (issue 9): optional; Debian's libopenmpi-dev. `lsm` links it and splits
# its force pass over the ranks when started by mpirun.
find_package(MPI COMPONENTS CXX)
include(CMakeDependentOption)
cmake_dependent_option(LSM_MPI "Build the MPI layer (lsm_parallel) and its mpirun tests" ON
  "MPI_CXX_FOUND" OFF)
if(LSM_MPI)
  file(GLOB LSM_PARALLEL_SOURCES CONFIGURE_DEPENDS src/lsm/parallel/mpi_*.cpp)
  add_library(lsm_parallel STATIC ${LSM_PARALLEL_SOURCES})
  target_link_libraries(lsm_parallel PUBLIC lsm_core MPI::MPI_CXX)
endif()

# The Python module links the core into a shared object.
set_target_properties(lsm_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(lsm src/cli/main.cpp src/cli/plot.cpp)
target_link_libraries(lsm PRIVATE lsm_core CLI11::CLI11)
if(LSM_MPI)
  target_link_libraries(lsm PRIVATE lsm_parallel)
  target_compile_definitions(lsm PRIVATE LSM_WITH_MPI)
endif()

# `lsm plot` runs the package python/lsm_plot (matplotlib) under Debian's interpreter; it looks in
# the source tree first and then in python/ next to the executable, where the build copies it.
file(GLOB LSM_PLOT_SOURCES CONFIGURE_DEPENDS python/lsm_plot/*.py)
set(LSM_PLOT_COPIES)
foreach(src ${LSM_PLOT_SOURCES})
  get_filename_component(name ${src} NAME)
  set(copy ${CMAKE_BINARY_DIR}/python/lsm_plot/${name})
  add_custom_command(OUTPUT ${copy} COMMAND ${CMAKE_COMMAND} -E copy ${src} ${copy} DEPENDS ${src})
  list(APPEND LSM_PLOT_COPIES ${copy})
endforeach()
add_custom_target(lsm_plot_package ALL DEPENDS ${LSM_PLOT_COPIES})
add_dependencies(lsm lsm_plot_package)
target_compile_definitions(lsm PRIVATE LSM_PYTHON="/usr/bin/python3"
  LSM_PLOT_DIR="${CMAKE_SOURCE_DIR}/python")

if(LSM_BUILD_PYTHON)
  # Debian's interpreter, not whatever python3 is first on PATH.
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the lsm module")
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(lsm_python src/python/module.cpp)
  target_link_libraries(lsm_python PRIVATE lsm_core)
  set_target_properties(lsm_python PROPERTIES OUTPUT_NAME lsm
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
endif()

if(LSM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB LSM_TEST_SOURCES CONFIGURE_DEPENDS tests/*.cpp)
  add_executable(lsm_tests ${LSM_TEST_SOURCES})
  target_link_libraries(lsm_tests PRIVATE lsm_core GTest::gtest GTest::gtest_main)
  # The tests build specs with designated initializers naming only what they set; g++ 12 warns
  # about every member left to its default there.
  target_compile_options(lsm_tests PRIVATE -Wno-missing-field-initializers)
  target_compile_definitions(lsm_tests PRIVATE
    LSM_EXE="$<TARGET_FILE:lsm>" LSM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  add_dependencies(lsm_tests lsm)
  gtest_discover_tests(lsm_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  if(LSM_LONG_TESTS)
    # Tests named DISABLED_ are the long ones of the test binary (the gouge on more seeds and a
    # longer layer): ctest -L long runs them; the default suite lists them as disabled.
    add_test(NAME long_gouge_steadiness
             COMMAND lsm_tests --gtest_also_run_disabled_tests --gtest_filter=FaultExperiment.DISABLED_*)
    set_tests_properties(long_gouge_steadiness PROPERTIES LABELS long TIMEOUT 3600)
  endif()
  if(LSM_MPI)
    # MPI programs run under mpirun (oversubscribed: more ranks than cores is fine for tests; CI
    # runs as root, which OpenMPI refuses unless told).
    add_executable(test_mpi_reduce tests/mpi/test_reduce.cpp)
    target_link_libraries(test_mpi_reduce PRIVATE lsm_parallel)
    foreach(np 1 2 4)
      add_test(NAME mpi_reduce_np${np}
               COMMAND ${MPIEXEC_EXECUTABLE} --oversubscribe ${MPIEXEC_NUMPROC_FLAG} ${np}
                       $<TARGET_FILE:test_mpi_reduce>)
      set_tests_properties(mpi_reduce_np${np} PROPERTIES TIMEOUT 120 LABELS mpi
        ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
    endforeach()
    # Whole runs of `lsm run` on 2 and 4 ranks write the serial run's files byte for byte; a
    # checkpoint of 2 ranks resumes on 4 and one of 4 on 1.
    set(LSM_MPI_RUN ${CMAKE_SOURCE_DIR}/tests/mpi/run_equivalence.py $<TARGET_FILE:lsm> ${MPIEXEC_EXECUTABLE})
    set(LSM_MPI_SCENARIO ${CMAKE_SOURCE_DIR}/tests/mpi/tension_wall.toml)
    add_test(NAME mpi_run_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_SCENARIO} ${CMAKE_BINARY_DIR}/mpi_run_np2)
    add_test(NAME mpi_run_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_SCENARIO} ${CMAKE_BINARY_DIR}/mpi_run_np4)
    add_test(NAME mpi_resume_np2_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_SCENARIO}
             ${CMAKE_BINARY_DIR}/mpi_resume_np2_np4 --resume-ranks 4)
    add_test(NAME mpi_resume_np4_np1 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_SCENARIO}
             ${CMAKE_BINARY_DIR}/mpi_resume_np4_np1 --resume-ranks 1)
    # rank 0 alone cannot create the output folder: every rank must stop with its one error line
    add_test(NAME mpi_unwritable_output_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_SCENARIO}
             ${CMAKE_BINARY_DIR}/mpi_unwritable_output --expect-refusal "cannot be created"
             --out /proc/lsm-no-such-folder/out)
    # The distributed step (each rank integrating a strip of sum blocks, halo exchange): a block of
    # four sum blocks pulled apart between plates, a pressure plate and a loaded wall across every
    # rank (tests/mpi/strip_drivers.toml), and in stages (strip_stages.toml); the elastic experiment (plates, series measurements) and
    # the waves one (receivers read every step), shortened.
    set(LSM_MPI_STRIP ${CMAKE_SOURCE_DIR}/tests/mpi/strip_drivers.toml)
    set(LSM_MPI_PLAIN ${CMAKE_SOURCE_DIR}/tests/mpi/plain_lattice.toml)
    # (its 20 energy samples and 4 series steps read the owned particles alone: 2 syncs, for the
    # checkpoints, the last step's one of them)
    add_test(NAME mpi_chained_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_PLAIN}
             ${CMAKE_BINARY_DIR}/mpi_chained_np2 --unbroken --chained --max-syncs 2)
    add_test(NAME mpi_chained_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_PLAIN}
             ${CMAKE_BINARY_DIR}/mpi_chained_np4 --unbroken --chained)
    add_test(NAME mpi_chained_resume_np2_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_PLAIN}
             ${CMAKE_BINARY_DIR}/mpi_chained_resume_np2_np4 --unbroken --resume-ranks 4)
    # The gouge experiment with its bare-fault side run, both distributed (examples/gouge.toml).
    add_test(NAME mpi_gouge_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${CMAKE_SOURCE_DIR}/examples/gouge.toml
             ${CMAKE_BINARY_DIR}/mpi_gouge_np2 --frictional --set output.checkpoint_interval=1000)
    add_test(NAME mpi_strip_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_STRIP} ${CMAKE_BINARY_DIR}/mpi_strip_np2)
    add_test(NAME mpi_strip_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_STRIP} ${CMAKE_BINARY_DIR}/mpi_strip_np4)
    add_test(NAME mpi_strip_resume_np4_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_STRIP}
             ${CMAKE_BINARY_DIR}/mpi_strip_resume_np4_np2 --resume-ranks 2)
    add_test(NAME mpi_stages_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${CMAKE_SOURCE_DIR}/tests/mpi/strip_stages.toml
             ${CMAKE_BINARY_DIR}/mpi_stages_np4)
    # The elastic and waves experiments gather their gauge's and receivers' particles alone (at
    # most 2 full-state syncs: the checkpoint, the end; 50 and 4,000 before).
    add_test(NAME mpi_elastic_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${CMAKE_SOURCE_DIR}/examples/elastic.toml
             ${CMAKE_BINARY_DIR}/mpi_elastic_np4 --unbroken --set time.steps=1000 --set output.checkpoint_interval=1000
             --max-syncs 2)
    add_test(NAME mpi_waves_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${CMAKE_SOURCE_DIR}/examples/waves.toml
             ${CMAKE_BINARY_DIR}/mpi_waves_np2 --unbroken --set lattice.nx=600 --set time.steps=4000
             --set output.checkpoint_interval=4000 --set output.snapshot_interval=0 --max-syncs 2)
    # Resumed on other ranks: ranks > 0 read the experiment's series back (series.csv,
    # seismograms.csv) from their copy of the run folder.
    add_test(NAME mpi_elastic_resume_np2_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${CMAKE_SOURCE_DIR}/examples/elastic.toml
             ${CMAKE_BINARY_DIR}/mpi_elastic_resume_np2_np4 --unbroken --set time.steps=1000 --resume-ranks 4)
    add_test(NAME mpi_waves_resume_np2_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${CMAKE_SOURCE_DIR}/examples/waves.toml
             ${CMAKE_BINARY_DIR}/mpi_waves_resume_np2_np4 --unbroken --set lattice.nx=300 --set time.steps=3000
             --resume-ranks 4)
    # Friction on N ranks: a periodic block pressed and sheared by a plate over a frictional moving
    # wall, breaking (tests/mpi/friction_shear.toml, 100-500 contacts), on 2 and 4 ranks with the
    # solve shared (friction.mpi_replicate_at_most = 0: each contact solved by one rank), on 2
    # ranks with it replicated (the default for so few contacts: each rank solves them all), on 4
    # switching between the two (friction.mpi_replicate_at_most = 40 contacts a sweep: the limit
    # passes the contacts back and forth), and its checkpoint of 4 ranks resumed on 2, switching
    # too (the limit is the scenario's, not a checkpoint's).
    set(LSM_MPI_FRICTION ${CMAKE_SOURCE_DIR}/tests/mpi/friction_shear.toml)
    add_test(NAME mpi_friction_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_friction_np2 --frictional
             --set friction.mpi_replicate_at_most=0 --friction-plans shared)
    add_test(NAME mpi_friction_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_friction_np4 --frictional
             --set friction.mpi_replicate_at_most=0 --friction-plans shared)
    add_test(NAME mpi_friction_replicated_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_friction_replicated_np2 --frictional --friction-plans replicated)
    add_test(NAME mpi_friction_switch_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_friction_switch_np4 --frictional
             --set friction.mpi_replicate_at_most=40 --friction-plans switch)
    add_test(NAME mpi_friction_resume_np4_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_friction_resume_np4_np2 --resume-ranks 2 --frictional
             --set friction.mpi_replicate_at_most=40 --friction-plans switch --resumed-friction-plans switch)
    # The stick-slip experiment (tests/mpi/stick_slip.toml) on 2 and 4 ranks: at most 25 full-state
    # syncs in its 5,351 steps (the neighbour rebuilds' and the stages' ends; its 535 series samples
    # gather the fault's bands and the plates' members alone, its consolidation's settled tests
    # sum per block), the friction solve replicated.
    set(LSM_MPI_STICK_SLIP ${CMAKE_SOURCE_DIR}/tests/mpi/stick_slip.toml)
    foreach(np 2 4)
      add_test(NAME mpi_stick_slip_np${np} COMMAND /usr/bin/python3 ${LSM_MPI_RUN} ${np} ${LSM_MPI_STICK_SLIP}
               ${CMAKE_BINARY_DIR}/mpi_stick_slip_np${np} --unbroken --frictional --max-syncs 25
               --friction-plans replicated)
    endforeach()
    # The gouge split over ranks that each own particles (tests/mpi/gouge_blocks.toml, three sum
    # blocks, grains): its series samples (115) gather the bands, the plates' and grains' members
    # and sum the velocity profile per block: at most 30 full-state syncs (20: rebuilds, checkpoints).
    add_test(NAME mpi_gouge_blocks_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${CMAKE_SOURCE_DIR}/tests/mpi/gouge_blocks.toml
             ${CMAKE_BINARY_DIR}/mpi_gouge_blocks_np2 --unbroken --frictional --max-syncs 30)
    # A dense frictional packing (bench_friction's, 64 x 64, written by bench/mpi_friction_packing.py)
    # on 2 ranks, its checkpoint resumed on 1: about three contacts a particle, so every step's
    # first kick reuses the last kick's warm start (FrictionCarry), and the checkpoint carries it;
    # its contact builds keep the contacts from the positions each rank holds (--local-builds).
    set(LSM_MPI_PACKING ${CMAKE_BINARY_DIR}/mpi_friction_packing_resume_np2_np1)
    add_test(NAME mpi_friction_packing_resume_np2_np1 COMMAND /bin/sh -c
             "/usr/bin/python3 ${CMAKE_SOURCE_DIR}/bench/mpi_friction_packing.py ${LSM_MPI_PACKING}/scenario 64 64 && /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/mpi/run_equivalence.py $<TARGET_FILE:lsm> ${MPIEXEC_EXECUTABLE} 2 ${LSM_MPI_PACKING}/scenario/mpi_friction.toml ${LSM_MPI_PACKING}/run --frictional --local-builds --friction-plans shared --set friction.mpi_replicate_at_most=0 --set time.steps=60 --resume-ranks 1")
    # The same packing from rest on 4 ranks, its checkpoint resumed on 2: the shared friction solve
    # (FrictionShare) with line passes and exact solves on the gathered state, and a new owner
    # fetching a contact's memory.
    set(LSM_MPI_PACKING4 ${CMAKE_BINARY_DIR}/mpi_friction_packing_resume_np4_np2)
    add_test(NAME mpi_friction_packing_resume_np4_np2 COMMAND /bin/sh -c
             "/usr/bin/python3 ${CMAKE_SOURCE_DIR}/bench/mpi_friction_packing.py ${LSM_MPI_PACKING4}/scenario 64 64 && /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/mpi/run_equivalence.py $<TARGET_FILE:lsm> ${MPIEXEC_EXECUTABLE} 4 ${LSM_MPI_PACKING4}/scenario/mpi_friction.toml ${LSM_MPI_PACKING4}/run --frictional --friction-plans shared --set friction.mpi_replicate_at_most=0 --set time.steps=40 --resume-ranks 2")
    # A packing whose bottom wall rises into it (bench/mpi_friction_packing.py --rising, 64 x 64:
    # a sum block a rank) on 2 ranks, shared, its checkpoint at step 30 resumed on 1: builds that
    # keep the pairs' contacts but not the walls' (the failed refill rewrites the walls' in place;
    # the two walls' contacts are solved by different ranks). A deferred pair memory store that also stored the
    # walls' contacts after such a refill wrote NaN over a wall's memory (unstable at step 30).
    # Loose tolerance: from rest the dense packing takes 262 sweeps a solve at 1e-9, 56 at 1e-6.
    set(LSM_MPI_RISING ${CMAKE_BINARY_DIR}/mpi_rising_wall_resume_np2_np1)
    add_test(NAME mpi_rising_wall_resume_np2_np1 COMMAND /bin/sh -c
             "/usr/bin/python3 ${CMAKE_SOURCE_DIR}/bench/mpi_friction_packing.py ${LSM_MPI_RISING}/scenario 64 64 --rising 2e-4 && /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/mpi/run_equivalence.py $<TARGET_FILE:lsm> ${MPIEXEC_EXECUTABLE} 2 ${LSM_MPI_RISING}/scenario/mpi_friction.toml ${LSM_MPI_RISING}/run --frictional --unbroken --friction-plans shared --set friction.mpi_replicate_at_most=0 --set friction.tolerance=1e-6 --set time.steps=60 --set output.checkpoint_interval=30 --resume-ranks 1")
    # The DEM on N ranks (each rank's pass over its own particles' bonds and contacts, the shared
    # shear springs advanced alike, the rest fetched at the syncs): the same block as discs with
    # parallel bonds and shear springs (tests/mpi/dem_shear.toml) on 2 ranks, energy sampled every
    # 7 steps (some samples fall on a rebuild's step), each sample summed over the ranks in the
    # split pass, and the 24 neighbour rebuilds gathering the positions and springs alone: one
    # full-state sync, the end's (107 when each sample synced and ran the whole pass, 25 while
    # the rebuilds synced the whole state); and its checkpoint of 4 ranks resumed on 2.
    set(LSM_MPI_DEM ${CMAKE_SOURCE_DIR}/tests/mpi/dem_shear.toml)
    add_test(NAME mpi_dem_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_DEM} ${CMAKE_BINARY_DIR}/mpi_dem_np2
             --set output.energy_interval=7 --max-syncs 1)
    add_test(NAME mpi_dem_resume_np4_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_DEM}
             ${CMAKE_BINARY_DIR}/mpi_dem_resume_np4_np2 --resume-ranks 2)
    # A wall leaving the discs faster than the skin a step: after the rebuild it has no candidate,
    # and its force must be zero on every rank, as in the serial run.
    add_test(NAME mpi_dem_wall_retreat_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2
             ${CMAKE_SOURCE_DIR}/tests/mpi/dem_wall_retreat.toml ${CMAKE_BINARY_DIR}/mpi_dem_wall_retreat_np2 --unbroken)
    # Particles renumbered at every rebuild (neighbour.sort = "always", model/reorder.hpp): each
    # renumbering splits the blocks among the ranks again, so particles migrate between them; the
    # friction scenario on 4 ranks in rows of cells, along the Hilbert curve resumed from 4 ranks on
    # 2, the DEM's on 2 along the curve.
    set(LSM_MPI_SORTED --set "neighbour.sort=\"always\"")
    set(LSM_MPI_CURVE --set "neighbour.sort_order=\"hilbert\"")
    add_test(NAME mpi_sorted_friction_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_sorted_friction_np4 --frictional ${LSM_MPI_SORTED}
             --set friction.mpi_replicate_at_most=0 --friction-plans shared)
    add_test(NAME mpi_sorted_friction_resume_np4_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_sorted_friction_resume_np4_np2 --frictional --resume-ranks 2 ${LSM_MPI_SORTED} ${LSM_MPI_CURVE}
             --set friction.mpi_replicate_at_most=40 --friction-plans switch)
    add_test(NAME mpi_sorted_dem_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_DEM}
             ${CMAKE_BINARY_DIR}/mpi_sorted_dem_np2 ${LSM_MPI_SORTED} ${LSM_MPI_CURVE})
    # The grid order (neighbour.sort_order = "grid"): 4 ranks owning the 2 x 2 grid's sub-domains,
    # renumbered at every rebuild, the serial run sorted by the same grid (the solve shared).
    add_test(NAME mpi_grid_friction_np4 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 4 ${LSM_MPI_FRICTION}
             ${CMAKE_BINARY_DIR}/mpi_grid_friction_np4 --frictional ${LSM_MPI_SORTED}
             --set "neighbour.sort_order=\"grid\"" --set "neighbour.grid=[2,2]"
             --set friction.mpi_replicate_at_most=0 --friction-plans shared)
    # dem-compare on 2 ranks (its six runs and the calibration's probes distributed; the table and
    # every run folder the serial ones), shortened: a 16 x 20 block, 3,500 fracture steps.
    add_test(NAME mpi_dem_compare_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${CMAKE_SOURCE_DIR}/examples/dem-compare.toml
             ${CMAKE_BINARY_DIR}/mpi_dem_compare_np2 --dem-compare --set packing.region=[0.0,0.0,16.0,20.0]
             --set fracture.strain_rate=1e-4 --set time.steps=3500)
    # The other commands under mpirun (tests/mpi/cli_ranks.py): `lsm calibrate` prints the serial
    # command's lines (probes split over the ranks: 2,217 discs, two sum blocks), `lsm plot` draws
    # on rank 0 and exits 0; a rank killed mid-run leaves no scratch folder; SIGTERM to one rank
    # stops them all at one step with a checkpoint.
    set(LSM_MPI_CLI /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/mpi/cli_ranks.py $<TARGET_FILE:lsm> ${MPIEXEC_EXECUTABLE})
    add_test(NAME mpi_calibrate_np2 COMMAND ${LSM_MPI_CLI} ${CMAKE_BINARY_DIR}/mpi_calibrate_np2 calibrate 2
             ${CMAKE_SOURCE_DIR}/examples/dem_calibrate.toml --target-E 0.8 --target-nu 0.2
             --set packing.region=[0.0,0.0,46.0,46.0] --set packing.radius=[0.4,0.6] --set time.steps=400)
    add_test(NAME mpi_plot_np2 COMMAND ${LSM_MPI_CLI} ${CMAKE_BINARY_DIR}/mpi_plot_np2 plot 2 ${LSM_MPI_SCENARIO})
    add_test(NAME mpi_killed_rank_np2 COMMAND ${LSM_MPI_CLI} ${CMAKE_BINARY_DIR}/mpi_killed_rank_np2 killed 2
             ${LSM_MPI_STRIP} ${CMAKE_SOURCE_DIR}/examples/dem_calibrate.toml)
    add_test(NAME mpi_stopped_rank_np2 COMMAND ${LSM_MPI_CLI} ${CMAKE_BINARY_DIR}/mpi_stopped_rank_np2 stopped 2
             ${CMAKE_SOURCE_DIR}/tests/mpi/plain_lattice.toml)
    set_tests_properties(mpi_dem_compare_np2 mpi_calibrate_np2 mpi_plot_np2 mpi_killed_rank_np2 mpi_stopped_rank_np2
      PROPERTIES TIMEOUT 300 LABELS mpi
      ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_mpi_yield_when_idle=1;LSM_MPI_SPLIT=always")
    # Tens of thousands of small steps, each with a few collectives: beside another mpirun test's
    # busy-waiting ranks on the same cores every collective waits for a time slice (300 s instead
    # of 40), so these take both of ctest's slots (ctest -j2 runs nothing beside them).
    set_tests_properties(mpi_dem_compare_np2 mpi_calibrate_np2 PROPERTIES PROCESSORS 2)
    set_tests_properties(mpi_run_np2 mpi_run_np4 mpi_resume_np2_np4 mpi_resume_np4_np1
                         mpi_unwritable_output_np2 mpi_strip_np2 mpi_strip_np4 mpi_strip_resume_np4_np2
                         mpi_elastic_np4 mpi_waves_np2 mpi_elastic_resume_np2_np4 mpi_waves_resume_np2_np4 mpi_stages_np4
                         mpi_friction_np2 mpi_friction_np4 mpi_friction_replicated_np2 mpi_friction_switch_np4
                         mpi_friction_resume_np4_np2 mpi_stick_slip_np2 mpi_stick_slip_np4 mpi_gouge_blocks_np2
                         mpi_friction_packing_resume_np2_np1 mpi_friction_packing_resume_np4_np2 mpi_rising_wall_resume_np2_np1
                         mpi_dem_np2 mpi_dem_resume_np4_np2 mpi_dem_wall_retreat_np2
                         mpi_sorted_friction_np4 mpi_sorted_friction_resume_np4_np2 mpi_sorted_dem_np2
                         mpi_grid_friction_np4
                         mpi_chained_np2 mpi_chained_np4 mpi_chained_resume_np2_np4 mpi_gouge_np2
      PROPERTIES TIMEOUT 300 LABELS mpi
      # (split even where the model has fewer sum blocks than ranks: these test the split step)
      ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;LSM_MPI_SPLIT=always")
    # Left to choose, a model of one sum block on 2 ranks is not split: each rank runs the whole
    # step (the files the serial ones, the report says so).
    add_test(NAME mpi_whole_step_np2 COMMAND /usr/bin/python3 ${LSM_MPI_RUN} 2 ${LSM_MPI_SCENARIO}
             ${CMAKE_BINARY_DIR}/mpi_whole_step_np2 --whole-step)
    # LSM_MPI_SPLIT=always seen by one rank alone: the ranks agree (tests/mpi/cli_ranks.py).
    add_test(NAME mpi_split_one_rank_np2 COMMAND ${LSM_MPI_CLI} ${CMAKE_BINARY_DIR}/mpi_split_one_rank_np2
             split-one-rank 2 ${LSM_MPI_SCENARIO})
    # A held output folder refused on every rank (tests/mpi/cli_ranks.py).
    add_test(NAME mpi_held_folder_np2 COMMAND ${LSM_MPI_CLI} ${CMAKE_BINARY_DIR}/mpi_held_folder_np2 held 2
             ${LSM_MPI_SCENARIO})
    set_tests_properties(mpi_whole_step_np2 mpi_split_one_rank_np2 mpi_held_folder_np2 PROPERTIES TIMEOUT 300 LABELS mpi
      ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endif()
  if(LSM_BUILD_PYTHON)
    add_test(NAME python_module
             COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python)
    set_tests_properties(python_module PROPERTIES TIMEOUT 600
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;LSM_EXE=$<TARGET_FILE:lsm>;LSM_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
  endif()
endif()

if(LSM_BUILD_BENCH)
  file(GLOB LSM_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
  foreach(src ${LSM_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE lsm_core CLI11::CLI11)
    target_compile_definitions(${name} PRIVATE LSM_SOURCE_DIR_BENCH="${CMAKE_SOURCE_DIR}")
  endforeach()
  if(LSM_BUILD_TESTS AND LSM_LONG_TESTS)
    # The isotropy target of issue 6 on grains of the random lattice, compression and tension
    # (bench_isotropy --assert-below 10); not in the default suite, and CI's ctest skips -L long.
    foreach(load compression tension)
      set(steps 8000)
      if(load STREQUAL tension)
        set(steps 6000)  # tension peaks by a strain of 0.02
      endif()
      add_test(NAME isotropy_random_grains_${load}
               COMMAND bench_isotropy --scenario ${CMAKE_SOURCE_DIR}/examples/fracture_random_grains.toml
                       --load ${load} --seeds 10 --set time.steps=${steps} --assert-below 10
                       --out ${CMAKE_BINARY_DIR}/isotropy_${load})
      set_tests_properties(isotropy_random_grains_${load} PROPERTIES LABELS long TIMEOUT 14400)
    endforeach()
  endif()
endif()
