#pragma once
#include <stdexcept>

namespace lsm {
// Bad input found while building or checking a model: the message is one line naming what is wrong.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// Bad input that every MPI rank found alike (agreed by a collective): each rank ends normally,
// with no abort of the job, also after a run has been distributed.
struct AgreedInputError : InputError {
  using InputError::InputError;
};
}  // namespace lsm
