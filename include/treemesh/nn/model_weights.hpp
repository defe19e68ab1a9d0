#pragma once
// Loading model weights: a reference checkpoint (.pt, torch.save zip, via TorchCheckpoint:
// no Python) or treemesh's own weights file; every key and shape is checked against
// expected_state_dict() of the file's config (stored, or inferred from the shapes). Weights
// are copied tensor by tensor straight into the model's parameters, so a 1.6 GB file is
// never held twice.
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <torch/types.h>

#include "treemesh/util/dtype.hpp"
#include "treemesh/model/model_config.hpp"
#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh {

// The state-dict entries of a built model (model_state order) as names and shapes; equal to
// expected_state_dict(model.config()) (tested for every preset and odd configs). [O(keys)]
std::vector<NamedShape> layout_of(TreeMeshGPTImpl& m);

struct LoadOptions {
  torch::Dtype dtype = torch::kFloat;     // kFloat or kBFloat16 (inference)
  torch::Device device = torch::kCPU;
  const ModelConfig* expect = nullptr;    // if set, the file's config must equal it
};

struct LoadedModel {
  TreeMeshGPT model{nullptr};
  ModelConfig config;
  std::string format;  // "torch" (.pt), "tmw", "safetensors" or "random"
  nlohmann::json file_config;  // the .tmw's (or treemesh safetensors') JSON config ({} for .pt)
  int64_t int8_tensors = 0;    // int8 weights from the file that decode as int8 (bf16 on the CPU)
};

// Opens PATH (.pt / .pth / .ckpt as a torch.save archive with a 'model' state dict, a
// treemesh weights file or safetensors; WeightsSource tells them apart), builds the model from WeightsSource::model_config() and loads every
// tensor but the PointEmbed basis, which keeps its exact fixed values (a file's copy is only
// checked: an older treemesh stored it in bf16). An int8 weights file (convert-weights
// --dtype int8) loads its dequantized weights, and in bf16 on the CPU also hands each int8
// tensor to the decode GEMVs as stored (the model's DecodeState::use_int8). Throws Error "PATH: ..." for garbage,
// missing/unexpected/wrong-shape keys, a config out of range, or a config other than *expect.
// [O(file size)]
LoadedModel load_model(const std::string& path, const LoadOptions& opt = {});

// The one weights writer for models (atomic: temp file + rename): a .tmw, or safetensors
// when PATH ends in .safetensors (the config in __metadata__["treemesh_config"], as
// convert-weights writes it). Each tensor is stored as
// stored_dtype(name, its dtype, `dtype`): floating weights narrowed to `dtype` when given,
// else kept, the PointEmbed basis always float32. Config JSON {"format", "treemesh_version",
// "model_config", "dtype"} plus the entries of `extra` (e.g. a training step). Readable by
// `treemesh inspect-model` and load_model. [O(weights)]
void save_model(TreeMeshGPTImpl& model, const std::string& path, const nlohmann::json& extra = {},
                std::optional<DType> dtype = std::nullopt);

// Resolves --model: a path, or "random:PRESET[:SEED]" (random weights, for benchmarks and
// tests). [O(file size)]
LoadedModel load_model_spec(const std::string& spec, const LoadOptions& opt = {});

}  // namespace treemesh
