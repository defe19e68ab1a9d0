// treemesh convert-weights IN -o OUT.{tmw,safetensors} [--dtype keep|fp32|bf16|fp16|int8]: any
// weights file (PyTorch checkpoint, .tmw, safetensors) -> .tmw or safetensors (by OUT's
// extension), one tensor at a time (peak memory: the largest tensor, twice when
// converting), checked against the reference layout, written atomically. The PointEmbed
// basis is written as the exact fp32 values whatever the input stores or --dtype says.
// A safetensors output carries the same JSON config a .tmw holds, serialized into
// __metadata__["treemesh_config"] (metadata values must be strings), so that it loads
// without flags; __metadata__["format"] = "pt" is the hub's mark of PyTorch tensors.
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>

#include "options.hpp"
#include "command.hpp"
#include "treemesh/util/printable.hpp"
#include "treemesh/error.hpp"
#include "treemesh/ckpt/int8_weights.hpp"
#include "treemesh/ckpt/safetensors_file.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/version.hpp"

namespace {

struct Options {
  std::string input, output, dtype = "keep";
  bool no_check = false;
};

int run(const Options& o) {
  using namespace treemesh;
  const auto start = std::chrono::steady_clock::now();
  cli::check_output_file(o.output, {o.input}, {"tmw", "safetensors"});
  const bool to_safetensors = extension_of(o.output) == "safetensors";
  WeightsSource src = WeightsSource::open(o.input);
  const ModelConfig cfg = src.model_config();
  if (!o.no_check) {
    // A model treemesh can build and run (quant_bits 5..10, even width, sane sizes): a file
    // that no loader accepts is not written. --no-check converts any layout.
    try {
      cfg.validate();
    } catch (const Error& e) {
      fail("{}: {} (--no-check converts it anyway)", o.input, e.what());
    }
    require_state_dict(src.named_shapes(), cfg, o.input);
    src.check_point_embed_basis();
    // Every weight of the model is a float: an integer or bool tensor under a weight's name
    // would be written and then refused by every loader.
    for (const auto& t : src.tensors()) {
      if (t.dtype == DType::Int8 && !src.int8_scale(t))
        fail("{}: int8 weights '{}' have no scale tensor '{}'", o.input, printable(t.name, 200),
             printable(int8_scale_name(t.name), 200));
      if (!dtype_is_floating(t.dtype) && !src.int8_scale(t))
        fail("{}: tensor '{}' is {}, not a floating-point weight", o.input, printable(t.name, 200), dtype_name(t.dtype));
    }
  }
  const bool keep = o.dtype == "keep", to_int8 = o.dtype == "int8";
  // int8: the decode weights as int8 with per-row scales, every other float as bf16 (the
  // dtype int8 decoding runs in)
  const DType target = keep ? DType::Float32 : to_int8 ? DType::BFloat16 : dtype_from_name(o.dtype);
  if (!keep && !dtype_is_floating(target)) fail("--dtype must be keep, fp32, bf16, fp16 or int8");

  // Each source tensor becomes one output tensor, or two (int8 weights and their scale).
  std::vector<WeightsTensor> table;
  std::vector<bool> as_int8;  // per source tensor
  uint64_t in_bytes = 0;
  for (const auto& t : src.tensors()) {
    const bool q = src.int8_scale(t) ? (keep || to_int8) : to_int8 && int8_quantizable(t.name, t.shape);
    as_int8.push_back(q);
    WeightsTensor w;
    w.name = t.name;
    w.shape = t.shape;
    // an int8 source written as floats: only with a float --dtype (keep keeps int8)
    w.dtype = q ? DType::Int8 : src.int8_scale(t) ? target : stored_dtype(t.name, t.dtype, keep ? t.dtype : target);
    table.push_back(std::move(w));
    if (q) table.push_back({int8_scale_name(t.name), DType::Float32, {t.shape[0]}});
    in_bytes += t.bytes();
  }
  nlohmann::json config = src.config();
  config["format"] = "treemesh-weights";
  config.erase("state_dict_config");  // legacy sizes (treemesh < 0.2); model_config replaces them
  config["model_config"] = nlohmann::json::parse(config_to_json(cfg));
  config["converted_from"] = std::filesystem::path(o.input).filename().string();
  config["source_format"] = src.format_name();
  if (!keep) config["dtype"] = to_int8 ? "int8" : dtype_name(target);
  if (to_int8 || (keep && src.has_int8_weights()))
    config["quantization"] = {{"method", "int8, one symmetric scale per output row"},
                              {"scale_suffix", int8_scale_name("")},
                              {"floats", "bfloat16"}};
  else
    config.erase("quantization");

  // One writer or the other, fed the same tensors in the same order.
  std::optional<WeightsWriter> tmw_out;
  std::optional<SafetensorsWriter> st_out;
  if (to_safetensors) {
    std::vector<SafetensorsWriter::Spec> specs;
    for (const auto& w : table) specs.push_back({w.name, w.dtype, w.shape});
    config["treemesh_version"] = kVersion;
    st_out.emplace(o.output, specs, std::map<std::string, std::string>{{"format", "pt"}, {kSafetensorsConfigKey, config.dump()}});
  } else {
    tmw_out.emplace(o.output, config, table);
  }
  const bool tty = ::isatty(2);
  uint64_t done_bytes = 0;
  int last_pct = -1;
  std::vector<unsigned char> buf;
  const std::vector<float> exact_basis = point_embed_basis();
  auto write = [&](const void* p, size_t n) {
    if (st_out) st_out->write_next(p, n);
    else tmw_out->write_next(p, n);
  };
  for (size_t i = 0, out_i = 0; i < src.tensors().size(); ++i) {
    const SourceTensor& t = src.tensors()[i];
    const WeightsTensor& w = table[out_i];
    out_i += as_int8[i] ? 2 : 1;
    buf.resize(size_t(shape_numel(w.shape)) * size_t(dtype_size(w.dtype)));
    if (as_int8[i]) {  // int8 weights, then their scales
      const int64_t rows = t.shape[0], cols = t.shape[1];
      std::vector<float> scale(static_cast<size_t>(rows));
      if (const SourceTensor* sc = src.int8_scale(t)) {  // already int8: copied as stored
        src.read(t, buf.data(), buf.size());
        src.read(*sc, scale.data(), scale.size() * sizeof(float));
      } else {
        std::vector<uint16_t> bf16(size_t(rows * cols));
        src.read_as(t, DType::BFloat16, bf16.data(), bf16.size() * 2);
        quantize_rows_int8(bf16.data(), rows, cols, reinterpret_cast<int8_t*>(buf.data()), scale.data());
      }
      write(buf.data(), buf.size());
      write(scale.data(), scale.size() * sizeof(float));
    } else if (t.name == kPointEmbedBasisKey && w.dtype == DType::Float32 && buf.size() == exact_basis.size() * sizeof(float)) {
      std::memcpy(buf.data(), exact_basis.data(), buf.size());  // the fixed values, not a narrowed copy
      write(buf.data(), buf.size());
    } else {
      src.read_as(t, w.dtype, buf.data(), buf.size());
      write(buf.data(), buf.size());
    }
    done_bytes += t.bytes();
    const int pct = in_bytes ? static_cast<int>(100 * done_bytes / in_bytes) : 100;
    if (tty || pct / 10 != last_pct / 10 || i + 1 == src.tensors().size()) {
      std::fprintf(stderr, "%sconvert-weights: %zu/%zu tensors, %.1f/%.1f MB (%d%%)%s", tty ? "\r" : "", i + 1,
                   src.tensors().size(), done_bytes / 1e6, in_bytes / 1e6, pct, tty ? "" : "\n");
      last_pct = pct;
    }
  }
  if (st_out) st_out->finish();
  else tmw_out->finish();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (tty) std::fprintf(stderr, "\n");
  std::printf("wrote %s: %zu tensors, %s, %s, %.2f s\n", o.output.c_str(), table.size(), describe(cfg).c_str(),
              keep ? "dtypes kept" : to_int8 ? "int8 decode weights with per-row scales, bf16 elsewhere" : dtype_name(target),
              secs);
  return 0;
}

const bool registered = treemesh::cli::add_command(
    "convert-weights", "Convert a weights file (.pt, .tmw, .safetensors) to .tmw or .safetensors",
    [](CLI::App& sub) {
      auto o = std::make_shared<Options>();
      sub.add_option("input", o->input, "Checkpoint (.pt from torch.save, state dict under 'model'), .tmw or .safetensors")
          ->required()->check(CLI::ExistingFile);
      sub.add_option("-o,--output", o->output, "Output .tmw or .safetensors file (by its extension; written atomically)")->required();
      sub.add_option("--dtype", o->dtype,
                     "dtype of the output: keep, fp32, bf16, fp16, or int8 (the weights a decode step reads as int8 "
                     "with one scale per output row, NAME_scale; bf16 elsewhere; loads as generate --dtype int8 runs)")
          ->check(CLI::IsMember({"keep", "fp32", "bf16", "fp16", "int8"}));
      sub.add_flag("--no-check", o->no_check, "Skip the check against the reference state-dict layout");
      return [o] { return run(*o); };
    });

}  // namespace
