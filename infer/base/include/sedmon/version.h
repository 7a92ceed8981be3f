#pragma once
// The sedmon version, from CMake's project(VERSION), recorded in exported models and the protocol.
namespace sed {
const char* Version();
}  // namespace sed
