// Precompiled header of treemesh_torch (picked up by src/CMakeLists.txt when present).
#pragma once
#include <torch/torch.h>
