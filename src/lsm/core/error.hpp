#pragma once
#include <stdexcept>

namespace lsm {
// Bad input found while building or checking a model: the message is one line naming what is wrong.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
}  // namespace lsm
