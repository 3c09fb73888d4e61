// Running a piece of work in a child process, so that a crash inside it (in a third-party
// library that reads untrusted input: Debian's HDF5 1.10.8 corrupts memory, segfaults and loops
// on crafted files) ends the child, not efflow. The readers of datasets and checkpoints use it to
// read a file once in a child before reading it for real (core/data/robomimic.cc,
// core/nn/serialize.cc): a file that takes the child down is refused with one line.
//
// Depends on: POSIX (fork, waitpid, pipe, setrlimit) and Linux (prctl); error.h.
#pragma once

#include <functional>
#include <string>

#include "efflow_export.h"

namespace efflow {

// What the messages of run_in_child_process say: every one starts with "'<file>': ".
struct ChildProcessOptions {
  std::string file;                          // what the child reads
  std::string library = "the HDF5 library";  // what may crash reading it
  // CPU seconds the child may use (RLIMIT_CPU): an endless loop on a damaged file ends there.
  long cpu_seconds = 60;
};

// For reading `file`: a CPU limit of 2 s + 5 s per MiB of the file, far more than reading a
// sound file takes (about 0.1 s per MiB for compressed images).
EFFLOW_EXPORT ChildProcessOptions reading_options(const std::string& file);

// Runs `body` in a forked child and waits for it. Returns when `body` returned. A UserError
// thrown by `body` is thrown again here with the same message, any other exception as an
// InternalError with its text; a child that dies is a UserError that says how:
//   "'x.hdf5': damaged file: the HDF5 library crashed reading it (SIGSEGV in the child process)"
//   (any crash signal; "the child process ended with exit status 1" for a sanitizer's report),
//   "'x.hdf5': damaged file: the HDF5 library did not finish reading it within 2 s of CPU time",
//   "'x.hdf5': reading it was killed (SIGKILL: out of memory, or past 2 s of CPU time)",
//   "'x.hdf5': reading it was interrupted (SIGINT)" (SIGTERM, SIGHUP).
// The child's stdout and stderr go to /dev/null (third-party noise and sanitizer reports of the
// child are not efflow's output); it leaves with _exit (no atexit handlers, no flushing of the
// parent's buffers) and is killed when the parent dies. When fork fails (no memory, process
// limit), `body` runs in this process.
//
// `body` must not use threads started before the fork (the child has only the calling thread)
// and should not write files: it is for reading. The protection holds for the file the child
// read: one that another program rewrites between the child's pass and the parent's own read is
// read unprotected. EFFLOW_IN_PROCESS_READS=1 in the environment
// runs every `body` in this process instead (to debug a crash inside the library, e.g. under
// gdb or with a sanitizer's report on stderr).
EFFLOW_EXPORT void run_in_child_process(const std::function<void()>& body,
                                        const ChildProcessOptions& options);

}  // namespace efflow
