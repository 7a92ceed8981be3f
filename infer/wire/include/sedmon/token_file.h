#pragma once
// Reads a shared secret (the daemon's --auth-token-file, a client's token) from a file: one line,
// the trailing newline (\n or \r\n) stripped. The file must be a regular file that only its owner
// can read: a token readable by group or others is refused rather than warned about, because a
// warning in a log nobody reads protects nothing (ssh refuses a readable private key the same
// way). docs/security.md. Thread-safety: a pure function of the file.

#include <string>

namespace sed {

// On success *token holds the secret (never empty) and the result is true. Otherwise *error names
// the file and what is wrong (cannot be read, empty, too long, readable by group or others) and
// never contains the file's contents.
bool ReadTokenFile(const std::string& path, std::string* token, std::string* error);

// Whether a presented token equals the expected one, in a time that does not depend on where they
// differ (the session's Hello.auth_token, the HTTP side's bearer token).
bool SameToken(const std::string& presented, const std::string& expected);

}  // namespace sed
