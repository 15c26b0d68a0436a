#pragma once
#include <stdexcept>
#include <string>

namespace issmpc {

/// A problem with what the user gave: a scenario file, a data file, an option, a command-line value.
/// The message says what was wrong, where (file, line, key path) and what is allowed. The CLI prints
/// it and exits with status 2 before any work starts. Numerical outcomes (a solver that did not
/// converge, an integrator failure) are never InputErrors: they are status values in result structs.
/// Misuse of the library by the calling code (a null pointer, a vector of the wrong size, a call
/// out of order, an options struct the caller did not validate) throws std::invalid_argument or
/// std::logic_error instead: the CLI reports those as an internal failure (exit 1), not as bad input.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The InputError of a required key that is absent (ParseOptions). There is no value to point at,
/// so a caller that knows where the section was written (the scenario loader) catches this type and
/// adds that location.
class MissingKeyError : public InputError {
 public:
  using InputError::InputError;
};

}  // namespace issmpc
