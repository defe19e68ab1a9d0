#pragma once
// The decode kernels moved to the torch-free kernels library.
#include "treemesh/kernels/gemv.hpp"
