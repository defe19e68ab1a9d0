#pragma once
namespace treemesh {
inline constexpr const char* kVersion = "0.1.0";
}
