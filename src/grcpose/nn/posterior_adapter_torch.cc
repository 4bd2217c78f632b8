// The only translation unit that includes torch (docs/ARCHITECTURE.md, nn/): built as the shared
// module libgrcpose_torch.so that nn/posterior_adapter.cc loads (adapter_backend.h).
#include <ATen/ops/mkldnn_linear.h>
#include <dlfcn.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>

#include "grcpose/core/error.h"
#include "grcpose/core/rng.h"
#include "grcpose/nn/adapter_backend.h"

namespace grcpose {
namespace {

namespace tnn = torch::nn;
using torch::Tensor;

constexpr int kWidth = 128;  // token width (App. A)
constexpr int kHeads = 4;    // attention heads
constexpr int kFeedForward = 512;
constexpr int kBlocks = 3;         // candidate blocks and temporal blocks each
constexpr int kTimeCode = 9;       // [tau, sin(2^b pi tau), cos(2^b pi tau)], b = 0..3
constexpr double kMasked = -1e30;  // log-domain "minus infinity" that never makes NaNs
// Eval-mode full-sequence loss every this many steps when training on windows (checkpoint and
// plateau use it; a window's loss is not comparable across windows).
constexpr int kEvalEvery = 10;

// torch's thread count and RNG are process-wide: trainings and inferences run one at a time.
std::mutex& TorchMutex() {
  static std::mutex mutex;
  return mutex;
}

// Inference-only layers. x W^T + b through oneDNN's inner product (libtorch's mkldnn_linear)
// instead of the BLAS: Debian's OpenBLAS 0.3.21 runs its Haswell kernels on AVX-512 CPUs it does
// not know (Zen 4), and at these sizes oneDNN, which dispatches on the instruction set, took 0.59
// of its time (6400 rows, the network's five shapes, conversions included). Values agree to float
// rounding. Training keeps torch's modules (and their autograd); so does the loss it evaluates.
Tensor InferenceLinear(const Tensor& x, const Tensor& weight, const Tensor& bias) {
  if (!at::hasMKLDNN()) return torch::linear(x, weight, bias);
  std::vector<int64_t> sizes = x.sizes().vec();
  const Tensor rows = x.reshape({-1, sizes.back()}).contiguous();
  const Tensor y = at::mkldnn_linear(rows.to_mkldnn(), weight, bias).to_dense();
  sizes.back() = weight.size(0);
  return y.view(sizes);
}

Tensor Apply(tnn::Linear& fc, const Tensor& x, bool inference) {
  return inference ? InferenceLinear(x, fc->weight, fc->bias) : fc->forward(x);
}

// torch's multi-head self-attention (q scaled by 1 / sqrt(head width), padded keys ignored) with
// InferenceLinear projections. h: [L, N, E]; key_padding: [N, L] bool or undefined.
Tensor InferenceSelfAttention(tnn::MultiheadAttention& mha, const Tensor& h,
                              const Tensor& key_padding) {
  const int64_t length = h.size(0), batch = h.size(1), head_width = kWidth / kHeads;
  const std::vector<Tensor> qkv =
      InferenceLinear(h, mha->in_proj_weight, mha->in_proj_bias).chunk(3, -1);
  auto heads = [&](const Tensor& t) {  // [L, N, E] -> [N * H, L, E / H]
    return t.contiguous().view({length, batch * kHeads, head_width}).transpose(0, 1);
  };
  const Tensor q = heads(qkv[0]) * (1.0 / std::sqrt(static_cast<double>(head_width)));
  Tensor scores = torch::bmm(q, heads(qkv[1]).transpose(1, 2));  // [N * H, L, L]
  if (key_padding.defined()) {
    scores = scores.view({batch, kHeads, length, length})
                 .masked_fill(key_padding.view({batch, 1, 1, length}),
                              -std::numeric_limits<float>::infinity())
                 .view({batch * kHeads, length, length});
  }
  const Tensor mixed = torch::bmm(torch::softmax(scores, -1), heads(qkv[2]));
  return InferenceLinear(mixed.transpose(0, 1).contiguous().view({length, batch, kWidth}),
                         mha->out_proj->weight, mha->out_proj->bias);
}

// Pre-norm Transformer encoder block: x + Drop(MHA(LN x)), then x + Drop(FF(LN x)).
struct PreNormBlockImpl : tnn::Module {
  PreNormBlockImpl(double dropout)
      : norm1(tnn::LayerNormOptions({kWidth})),
        attention(tnn::MultiheadAttentionOptions(kWidth, kHeads).dropout(dropout)),
        norm2(tnn::LayerNormOptions({kWidth})),
        fc1(kWidth, kFeedForward),
        fc2(kFeedForward, kWidth),
        drop(dropout) {
    register_module("norm1", norm1);
    register_module("attention", attention);
    register_module("norm2", norm2);
    register_module("fc1", fc1);
    register_module("fc2", fc2);
    register_module("drop", drop);
  }
  // x: [L, N, 128]; key_padding: [N, L] bool (true = ignore) or undefined. `inference`: eval
  // mode through the inference-only layers (dropout is the identity then).
  Tensor forward(Tensor x, const Tensor& key_padding, bool inference = false) {
    const Tensor h = norm1(x);
    if (inference) {
      x = x + InferenceSelfAttention(attention, h, key_padding);
      return x + Apply(fc2, torch::gelu(Apply(fc1, norm2(x), true)), true);
    }
    const Tensor a = std::get<0>(attention(h, h, h, key_padding, /*need_weights=*/false));
    x = x + drop(a);
    return x + drop(fc2(drop(torch::gelu(fc1(norm2(x))))));
  }
  tnn::LayerNorm norm1;
  tnn::MultiheadAttention attention;
  tnn::LayerNorm norm2;
  tnn::Linear fc1, fc2;
  tnn::Dropout drop;
};
TORCH_MODULE(PreNormBlock);

// LN(128) -> 128 -> GELU -> [64 -> GELU ->] out; the final layer optionally zero-initialised.
struct HeadImpl : tnn::Module {
  HeadImpl(int out, bool with_middle, bool zero_final)
      : norm(tnn::LayerNormOptions({kWidth})),
        fc1(kWidth, kWidth),
        middle(with_middle ? kWidth : 1, with_middle ? 64 : 1),
        final_layer(with_middle ? 64 : kWidth, out),
        with_middle_(with_middle) {
    register_module("norm", norm);
    register_module("fc1", fc1);
    if (with_middle_) register_module("middle", middle);
    register_module("final", final_layer);
    if (zero_final) {
      torch::NoGradGuard no_grad;
      final_layer->weight.zero_();
      final_layer->bias.zero_();
    }
  }
  Tensor forward(const Tensor& x, bool inference = false) {
    Tensor h = torch::gelu(Apply(fc1, norm(x), inference));
    if (with_middle_) h = torch::gelu(Apply(middle, h, inference));
    return Apply(final_layer, h, inference);
  }
  tnn::LayerNorm norm;
  tnn::Linear fc1, middle, final_layer;
  bool with_middle_;
};
TORCH_MODULE(Head);

struct NetOutputs {
  Tensor emission;     // [T, K]
  Tensor pose_raw;     // [T, K, 6]
  Tensor reliability;  // [T, 3]: observability, temperature, rotation noise (raw)
};

// The posterior adapter network of Appendix A ("Posterior adapter"). Zero-initialised final
// emission, pose-update and reliability layers (the last is this code's addition, so that the
// untrained adapter gives exactly the parent's o_t, tau_t and sigma_R,t).
struct AdapterNetImpl : tnn::Module {
  explicit AdapterNetImpl(double dropout)
      : input_norm(tnn::LayerNormOptions({kAdapterInputDim})),
        input_fc1(kAdapterInputDim, kWidth),
        input_fc2(kWidth, kWidth),
        pool_head(1, false, false),
        time_projection(kTimeCode, kWidth),
        emission_head(1, false, true),
        pose_head(6, false, true),
        reliability_head(3, true, true) {
    register_module("input_norm", input_norm);
    register_module("input_fc1", input_fc1);
    register_module("input_fc2", input_fc2);
    for (int b = 0; b < kBlocks; ++b) {
      candidate_blocks.push_back(
          register_module("candidate" + std::to_string(b), PreNormBlock(dropout)));
      temporal_blocks.push_back(
          register_module("temporal" + std::to_string(b), PreNormBlock(dropout)));
    }
    register_module("pool_head", pool_head);
    register_module("time_projection", time_projection);
    register_module("emission_head", emission_head);
    register_module("pose_head", pose_head);
    register_module("reliability_head", reliability_head);
  }

  // features [T, K, 27]; padding [T, K] bool (true = padded row); time_code [T]. `inference`:
  // eval mode through the inference-only layers (Infer).
  NetOutputs forward(const Tensor& features, const Tensor& padding, const Tensor& time_code,
                     bool inference = false) {
    // Frames without rows attend over their (zero) padding instead of nothing (no NaN).
    const Tensor nonempty = (~padding).any(1, /*keepdim=*/true);
    const Tensor key_padding = padding & nonempty;
    Tensor z =
        Apply(input_fc2, torch::gelu(Apply(input_fc1, input_norm(features), inference)), inference);
    Tensor x = z.transpose(0, 1);  // [T, K, 128] -> [K, T, 128]
    for (auto& block : candidate_blocks) x = block->forward(x, key_padding, inference);
    z = x.transpose(0, 1);
    const Tensor pool_logits =
        pool_head->forward(z, inference).squeeze(-1).masked_fill(key_padding, -1e9);
    const Tensor pooled = (torch::softmax(pool_logits, 1).unsqueeze(-1) * z).sum(1);  // [T, 128]
    Tensor s = (pooled + Apply(time_projection, TimeEncoding(time_code), inference)).unsqueeze(1);
    for (auto& block : temporal_blocks) s = block->forward(s, Tensor(), inference);  // [T, 1, 128]
    const Tensor context = s.squeeze(1);                                             // [T, 128]
    const Tensor u = z + context.unsqueeze(1);
    return {emission_head->forward(u, inference).squeeze(-1), pose_head->forward(u, inference),
            reliability_head->forward(context, inference)};
  }

  static Tensor TimeEncoding(const Tensor& tau) {
    std::vector<Tensor> parts{tau};
    for (int b = 0; b < 4; ++b) {
      const Tensor arg = tau * (std::pow(2.0, b) * std::numbers::pi);
      parts.push_back(torch::sin(arg));
      parts.push_back(torch::cos(arg));
    }
    return torch::stack(parts, 1);  // [T, 9]
  }

  tnn::LayerNorm input_norm;
  tnn::Linear input_fc1, input_fc2;
  std::vector<PreNormBlock> candidate_blocks, temporal_blocks;
  Head pool_head;
  tnn::Linear time_projection;
  Head emission_head, pose_head, reliability_head;
};
TORCH_MODULE(AdapterNet);

// The problem as tensors (float network inputs, double recursion inputs).
struct ProblemTensors {
  int64_t t = 0, k = 0;
  Tensor features, padding, time_code;                                 // network
  Tensor emission, observability, tau, sigma_r;                        // parent, double
  Tensor cost, transport_open, log_stay, log_jump;                     // recursion, double
  Tensor target, target_neg_entropy, frame_weight, pose, parent_pose;  // loss (may be undefined)
};

Tensor FromDoubles(const std::vector<double>& v, std::vector<int64_t> shape) {
  return torch::from_blob(const_cast<double*>(v.data()), shape, torch::kFloat64).clone();
}

ProblemTensors ToTensors(const AdapterProblem& p) {
  ProblemTensors out;
  out.t = p.num_frames;
  out.k = p.max_k;
  const int64_t t = out.t, k = out.k;
  out.features = torch::from_blob(const_cast<float*>(p.features.data()), {t, k, kAdapterInputDim},
                                  torch::kFloat32)
                     .clone();
  std::vector<int64_t> counts(p.k.begin(), p.k.end());
  const Tensor k_t = torch::tensor(counts, torch::kInt64).view({t, 1});
  out.padding = torch::arange(k, torch::kInt64).view({1, k}) >= k_t;
  out.time_code = FromDoubles(p.time_code, {t}).to(torch::kFloat32);
  out.emission = FromDoubles(p.emission, {t, k});
  out.observability = FromDoubles(p.observability, {t});
  out.tau = FromDoubles(p.tau, {t});
  out.sigma_r = FromDoubles(p.sigma_r, {t});
  out.cost = FromDoubles(p.cost, {t, k, k});
  std::vector<double> open(p.transport_open.begin(), p.transport_open.end());
  out.transport_open = FromDoubles(open, {t});
  out.log_stay = FromDoubles(p.log_stay, {t});
  out.log_jump = FromDoubles(p.log_jump, {t});
  if (!p.target.empty()) {
    out.target = FromDoubles(p.target, {t, k});
    out.target_neg_entropy = torch::xlogy(out.target, out.target).sum(1);  // sum pi* log pi*
    out.frame_weight = FromDoubles(p.frame_weight, {t}) * (~out.padding).any(1).to(torch::kFloat64);
    out.pose = FromDoubles(p.pose, {t, k, 12});
    out.parent_pose = FromDoubles(p.parent_pose, {t, 12});
  }
  return out;
}

ProblemTensors Window(const ProblemTensors& full, int64_t begin, int64_t length) {
  ProblemTensors w = full;
  w.t = length;
  for (Tensor* x : {&w.features, &w.padding, &w.time_code, &w.emission, &w.observability, &w.tau,
                    &w.sigma_r, &w.cost, &w.transport_open, &w.log_stay, &w.log_jump, &w.target,
                    &w.target_neg_entropy, &w.frame_weight, &w.pose, &w.parent_pose}) {
    if (x->defined()) *x = x->narrow(0, begin, length);
  }
  // The window's first frame has no previous frame inside it.
  w.transport_open = w.transport_open.clone();
  w.transport_open[0] = 0.0;
  return w;
}

// o_t, tau_t, sigma_R,t from the reliability head: multiplicative corrections of the parent's
// values, exactly the parent's for a zero head output (2 sigmoid(0) = exp(0) = 1).
struct Reliability {
  Tensor observability, tau, sigma_r;  // [T], double
};
Reliability ReliabilityOf(const NetOutputs& net, const ProblemTensors& p, double tau_floor,
                          double sigma_floor) {
  const Tensor raw = net.reliability.to(torch::kFloat64);
  const auto bounded = [](const Tensor& r) { return torch::exp(3.0 * torch::tanh(r / 3.0)); };
  Reliability out;
  out.observability = p.observability * 2.0 * torch::sigmoid(raw.select(1, 0));
  out.tau = torch::clamp_min(p.tau * bounded(raw.select(1, 1)), tau_floor);
  out.sigma_r = torch::clamp_min(p.sigma_r * bounded(raw.select(1, 2)), sigma_floor);
  return out;
}

// log P_t(h | i) for every frame [T, K, K]: the parent's kernel (eq. A4 with the leak state and
// the jump mixture of TemporalFilterOptions) at the adapted sigma_R,t.
Tensor LogKernels(const ProblemTensors& p, const Tensor& sigma_r, double leak_nats) {
  const Tensor col_pad = p.padding.unsqueeze(1);  // [T, 1, K] over h
  const Tensor inv_var = (1.0 / (sigma_r * sigma_r)).view({p.t, 1, 1});
  const Tensor row = (-p.cost * inv_var).masked_fill(col_pad, kMasked);
  Tensor lse;
  if (std::isfinite(leak_nats)) {
    const Tensor leak = torch::full({p.t, p.k, 1}, -leak_nats, row.options());
    lse = torch::logsumexp(torch::cat({row, leak}, 2), 2, /*keepdim=*/true);
  } else {
    lse = torch::logsumexp(row, 2, /*keepdim=*/true);
  }
  const Tensor stay = p.log_stay.view({p.t, 1, 1}) + row - lse;
  const Tensor jump = p.log_jump.view({p.t, 1, 1}).expand_as(stay);
  return torch::logaddexp(stay, jump).masked_fill(col_pad, kMasked);
}

// The differentiable transport recursion (eq. A6, the parent's TemporalFilter::Step):
// log q_t = logsoftmax_h[o_t l_{t,h} / tau_t + v_t gain r_t(h)], l = e + E.
Tensor Recursion(const ProblemTensors& p, const Tensor& emission_delta, const Reliability& rel,
                 double leak_nats, double gain) {
  const Tensor ell = p.emission + emission_delta.to(torch::kFloat64);
  const Tensor unary = (rel.observability.view({p.t, 1}) * ell / rel.tau.view({p.t, 1}))
                           .masked_fill(p.padding, kMasked);
  const Tensor kernels = LogKernels(p, rel.sigma_r, leak_nats);
  const auto open = p.transport_open.accessor<double, 1>();
  std::vector<Tensor> log_q;
  log_q.reserve(static_cast<size_t>(p.t));
  for (int64_t t = 0; t < p.t; ++t) {
    Tensor logits = unary[t];
    if (t > 0 && open[t] > 0) {
      const Tensor r = torch::logsumexp(log_q.back().unsqueeze(1) + kernels[t], 0);
      logits = (logits + gain * r).masked_fill(p.padding[t], kMasked);
    }
    log_q.push_back(torch::log_softmax(logits, 0));
  }
  return torch::stack(log_q, 0);
}

// The bounded Lie update [omega, v]: each 3-vector of the head scaled into the unit ball, then
// to 8 degrees and 1.5 cm.
Tensor BoundedUpdate(const Tensor& raw) {
  const Tensor r = raw.to(torch::kFloat64);
  auto unit = [](const Tensor& v) {
    const Tensor scale = torch::clamp_max(torch::rsqrt((v * v).sum(-1, true) + 1e-12), 1.0);
    return v * scale;
  };
  return torch::cat({unit(r.narrow(-1, 0, 3)) * kMaxUpdateAngleRad,
                     unit(r.narrow(-1, 3, 3)) * kMaxUpdateTranslationM},
                    -1);
}

// exp of the skew matrix of omega (|omega| <= 8 deg), series to theta^6 (error < 1e-11).
Tensor So3ExpSmall(const Tensor& omega) {
  const Tensor x = omega.select(-1, 0), y = omega.select(-1, 1), z = omega.select(-1, 2);
  const Tensor zero = torch::zeros_like(x);
  std::vector<int64_t> shape = omega.sizes().vec();
  shape.back() = 3;
  shape.push_back(3);
  const Tensor k = torch::stack({zero, -z, y, z, zero, -x, -y, x, zero}, -1).view(shape);
  const Tensor th2 = (omega * omega).sum(-1).unsqueeze(-1).unsqueeze(-1);
  const Tensor a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0 - th2 * th2 * th2 / 5040.0;
  const Tensor b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0 - th2 * th2 * th2 / 40320.0;
  const Tensor eye = torch::eye(3, omega.options()).expand(shape);
  return eye + a * k + b * torch::matmul(k, k);
}

// L_geom (eq. A9): pi*-weighted elementwise L1 of the updated 4x4 against the parent, / 16.
Tensor GeometryLoss(const ProblemTensors& p, const Tensor& update) {
  const Tensor m = p.pose.narrow(-1, 0, 9).view({p.t, p.k, 3, 3});
  const Tensor t = p.pose.narrow(-1, 9, 3);
  const Tensor m_upd = torch::matmul(So3ExpSmall(update.narrow(-1, 0, 3)), m);
  const Tensor t_upd = t + update.narrow(-1, 3, 3);
  const Tensor m_bar = p.parent_pose.narrow(-1, 0, 9).view({p.t, 1, 3, 3});
  const Tensor t_bar = p.parent_pose.narrow(-1, 9, 3).view({p.t, 1, 3});
  const Tensor l1 = (m_upd - m_bar).abs().sum({-1, -2}) + (t_upd - t_bar).abs().sum(-1);
  return (p.target * l1 / 16.0).sum(1);  // [T]
}

struct LossTerms {
  Tensor total;
  Tensor log_q;
};

// L_seq = KL(pi* || q) + 20 L_geom + 0.002 H(q) + 0.001 |delta|^2 (eq. A9), frame means over
// the frames whose weight is 1.
LossTerms SequenceLoss(const ProblemTensors& p, const NetOutputs& net, const AdapterProblem& ap) {
  const Reliability rel = ReliabilityOf(net, p, ap.tau_floor, ap.sigma_r_floor);
  const Tensor log_q = Recursion(p, net.emission, rel, ap.leak_nats, ap.transport_gain);
  const Tensor w = p.frame_weight;
  const Tensor n = torch::clamp_min(w.sum(), 1.0);
  const Tensor kl = p.target_neg_entropy - (p.target * log_q).sum(1);
  const Tensor q = torch::exp(log_q);
  const Tensor entropy = -(q * log_q).sum(1);
  const Tensor update = BoundedUpdate(net.pose_raw);
  const Tensor rows = (~p.padding).to(torch::kFloat64) * w.view({p.t, 1});
  const Tensor delta_sq =
      ((update * update).sum(-1) * rows).sum() / torch::clamp_min(rows.sum(), 1.0);
  const Tensor total = (w * kl).sum() / n + 20.0 * (w * GeometryLoss(p, update)).sum() / n +
                       0.002 * (w * entropy).sum() / n + 0.001 * delta_sq;
  return {total, log_q};
}

std::vector<std::vector<double>> RowsOf(const Tensor& x, const AdapterProblem& p) {
  const Tensor c = x.to(torch::kFloat64).contiguous();
  const auto a = c.accessor<double, 2>();
  std::vector<std::vector<double>> out(static_cast<size_t>(p.num_frames));
  for (int t = 0; t < p.num_frames; ++t) {
    for (int h = 0; h < p.k[t]; ++h) out[t].push_back(a[t][h]);
  }
  return out;
}

std::vector<double> ValuesOf(const Tensor& x) {
  const Tensor c = x.to(torch::kFloat64).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

// torch's intra-op threads, and OpenBLAS's own pool (which torch does not set; it defaults to
// every core, and --threads is meant to bound the whole process).
void SetThreads(int threads) {
  torch::set_num_threads(threads);
  using SetBlasThreads = void (*)(int);
  static const SetBlasThreads set_blas_threads = [] {
    void* blas = dlopen("libopenblas.so.0", RTLD_LAZY | RTLD_NOLOAD);
    return blas != nullptr
               ? reinterpret_cast<SetBlasThreads>(dlsym(blas, "openblas_set_num_threads"))
               : nullptr;
  }();
  if (set_blas_threads != nullptr) set_blas_threads(threads);
}

// PosteriorAdapter's operations on libtorch (adapter_backend.h).
class TorchAdapterBackend final : public AdapterBackend {
 public:
  explicit TorchAdapterBackend(const AdapterTraining& training) : training_(training) {
    std::lock_guard<std::mutex> lock(TorchMutex());
    torch::manual_seed(training.seed);
    net_ = AdapterNet(training.dropout);
  }

  TrainReport Train(const AdapterProblem& problem, int steps,
                    const AdaptProgress& progress) override;
  AdapterOutputs Infer(const AdapterProblem& problem) const override;

  double Loss(const AdapterProblem& problem) const override {
    std::lock_guard<std::mutex> lock(TorchMutex());
    SetThreads(training_.threads);
    return EvalLoss(ToTensors(problem), problem);
  }

  int64_t NumParameters() const override {
    int64_t n = 0;
    for (const Tensor& p : net_->parameters()) n += p.numel();
    return n;
  }

  void Save(const std::filesystem::path& path) const override {
    std::lock_guard<std::mutex> lock(TorchMutex());
    try {
      torch::save(net_, path.string());
    } catch (const c10::Error& e) {
      throw InputError(
          path, std::string("cannot write the adapter weights: ") + e.what_without_backtrace());
    }
  }

  void Load(const std::filesystem::path& path) override {
    std::lock_guard<std::mutex> lock(TorchMutex());
    try {
      torch::load(net_, path.string());
    } catch (const c10::Error& e) {
      throw InputError(path, std::string("not adapter weights: ") + e.what_without_backtrace());
    }
  }

 private:
  std::vector<Tensor> Snapshot() const {
    std::vector<Tensor> out;
    for (const Tensor& p : net_->parameters()) out.push_back(p.detach().clone());
    return out;
  }
  void Restore(const std::vector<Tensor>& snapshot) {
    torch::NoGradGuard no_grad;
    const std::vector<Tensor> params = net_->parameters();
    for (size_t i = 0; i < params.size(); ++i) params[i].copy_(snapshot[i]);
  }
  double EvalLoss(const ProblemTensors& p, const AdapterProblem& ap) const {
    torch::NoGradGuard no_grad;
    net_->eval();
    const NetOutputs out = net_->forward(p.features, p.padding, p.time_code);
    return SequenceLoss(p, out, ap).total.item<double>();
  }

  AdapterTraining training_;
  // forward() is not const in torch's module API; the parameters are shared, not copied.
  mutable AdapterNet net_{nullptr};
};

TrainReport TorchAdapterBackend::Train(const AdapterProblem& problem, int steps,
                                       const AdaptProgress& progress) {
  std::lock_guard<std::mutex> lock(TorchMutex());
  const AdapterTraining& cfg = training_;
  const int num_steps = steps >= 0 ? steps : cfg.steps;
  SetThreads(cfg.threads);
  torch::manual_seed(cfg.seed);  // dropout draws
  const ProblemTensors full = ToTensors(problem);
  const int window = cfg.FramesPerStep(problem.max_k);
  const bool windowed = window > 0 && window < full.t;
  torch::optim::AdamW optimizer(
      net_->parameters(),
      torch::optim::AdamWOptions(cfg.learning_rate).weight_decay(cfg.weight_decay));
  Rng rng(cfg.seed, 0, "adapter-window");
  TrainReport report;
  double best = std::numeric_limits<double>::infinity();
  int best_step = 0;
  std::vector<Tensor> best_params = Snapshot();
  auto consider = [&](double loss, int step) {
    if (!std::isfinite(loss) || loss >= best) return;
    if (loss < best * (1.0 - cfg.plateau_tolerance) || !std::isfinite(best)) best_step = step;
    best = loss;
    best_params = Snapshot();
  };
  for (int step = 0; step < num_steps; ++step) {
    if (windowed && step % kEvalEvery == 0) consider(EvalLoss(full, problem), step);
    const int64_t begin = windowed ? static_cast<int64_t>(rng.UniformInt(full.t - window + 1)) : 0;
    const ProblemTensors p = windowed ? Window(full, begin, window) : full;
    net_->train();
    const NetOutputs out = net_->forward(p.features, p.padding, p.time_code);
    const Tensor loss = SequenceLoss(p, out, problem).total;
    const double value = loss.item<double>();
    if (!windowed) consider(value, step);  // the loss of the parameters before this update
    optimizer.zero_grad();
    loss.backward();
    tnn::utils::clip_grad_norm_(net_->parameters(), cfg.gradient_clip);
    optimizer.step();
    report.loss_curve.push_back(value);
    report.steps_run = step + 1;
    if (progress) progress(step + 1, num_steps);
    if (cfg.patience > 0 && step - best_step >= cfg.patience) break;
  }
  consider(EvalLoss(full, problem), report.steps_run);
  Restore(best_params);
  report.best_loss = best;
  return report;
}

AdapterOutputs TorchAdapterBackend::Infer(const AdapterProblem& problem) const {
  std::lock_guard<std::mutex> lock(TorchMutex());
  SetThreads(training_.threads);
  torch::NoGradGuard no_grad;
  net_->eval();
  const ProblemTensors p = ToTensors(problem);
  const NetOutputs net =
      net_->forward(p.features, p.padding, p.time_code, training_.onednn_inference);
  const Reliability rel = ReliabilityOf(net, p, problem.tau_floor, problem.sigma_r_floor);
  AdapterOutputs out;
  out.emission_delta = RowsOf(net.emission, problem);
  out.observability = ValuesOf(rel.observability);
  out.tau = ValuesOf(rel.tau);
  out.sigma_r = ValuesOf(rel.sigma_r);
  out.log_q =
      RowsOf(Recursion(p, net.emission, rel, problem.leak_nats, problem.transport_gain), problem);
  const Tensor update = BoundedUpdate(net.pose_raw).contiguous();
  const auto u = update.accessor<double, 3>();
  out.pose_update.resize(static_cast<size_t>(problem.num_frames));
  for (int t = 0; t < problem.num_frames; ++t) {
    for (int h = 0; h < problem.k[t]; ++h) {
      Vec6 d;
      for (int j = 0; j < 6; ++j) d[j] = u[t][h][j];
      out.pose_update[t].push_back(d);
    }
  }
  return out;
}

}  // namespace
}  // namespace grcpose

// The module's entry points (adapter_backend.h).
extern "C" __attribute__((visibility("default"))) int grcpose_adapter_backend_abi() {
  return grcpose::kAdapterBackendAbi;
}
extern "C" __attribute__((visibility("default"))) grcpose::AdapterBackend*
grcpose_adapter_backend_create(const grcpose::AdapterTraining* training) {
  return new grcpose::TorchAdapterBackend(*training);
}
