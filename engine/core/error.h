#pragma once
// Errors that reach the user. Bad input is reported as an exception at the io boundary with a
// message that says what is wrong and where (file, frame, field), e.g.
//   "frames/frame_007.png: frame 7 is 640x480 but frame 0 is 320x240".
#include <stdexcept>
#include <string>

namespace fl {

// Base of every error facadelab reports to a user.
class Error : public std::runtime_error {
 public:
  // `where` names the file, frame, or field at fault (may be empty); `what` says what is wrong.
  Error(std::string where, const std::string& what);
  const std::string& where() const noexcept { return where_; }
  const std::string& message() const noexcept { return message_; }

 private:
  std::string where_;
  std::string message_;
};

// Input the user gave is unreadable, malformed or inconsistent (CLI exit code 1).
class InputError : public Error {
 public:
  using Error::Error;
};

// An options struct failed Check(): `where` is the field name.
class OptionError : public Error {
 public:
  using Error::Error;
};

// The job was cancelled through its stop token. Not a failure: callers discard the result.
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("cancelled") {}
};

// Throws OptionError(field, message) unless `ok`. Used by the options' Check().
void require(bool ok, const char* field, const std::string& message);

}  // namespace fl
