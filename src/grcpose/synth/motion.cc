#include "grcpose/synth/motion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace grcpose {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// s(t) = sum_k a_k sin(2 pi t / P_k + phi_k), normalised to unit RMS.
class SmoothSignal {
 public:
  SmoothSignal(Rng& rng, double min_period, double max_period, int terms = 3) {
    double power = 0.0;
    for (int k = 0; k < terms; ++k) {
      periods_.push_back(std::exp(rng.Uniform(std::log(min_period), std::log(max_period))));
      phases_.push_back(rng.Uniform(0.0, 2.0 * kPi));
      amps_.push_back(rng.Uniform(0.4, 1.0));
      power += 0.5 * amps_.back() * amps_.back();
    }
    for (double& a : amps_) a /= std::sqrt(power);
  }
  double operator()(double t) const {
    double s = 0.0;
    for (size_t k = 0; k < periods_.size(); ++k) {
      s += amps_[k] * std::sin(2.0 * kPi * t / periods_[k] + phases_[k]);
    }
    return s;
  }

 private:
  std::vector<double> periods_, phases_, amps_;
};

Vec3 RandomUnit(Rng& rng) {
  Vec3 v(rng.Normal(), rng.Normal(), rng.Normal());
  return v.normalized();
}

// Soft clamp of x to (-limit, limit), linear near 0.
double SoftClamp(double x, double limit) { return limit * std::tanh(x / limit); }

struct Burst {
  int start = 0, frames = 1;
  double peak_rad = 0.0;
  Vec3 axis = Vec3::UnitX();
  Vec2 shift = Vec2::Zero();
  // sin^2 bump over the burst, 0 outside.
  double Profile(int t) const {
    if (t < start || t >= start + frames) return 0.0;
    const double s = std::sin(kPi * (t - start + 0.5) / frames);
    return s * s;
  }
  // Go-and-return shake: sin over the burst.
  double Shake(int t) const {
    if (t < start || t >= start + frames) return 0.0;
    return std::sin(2.0 * kPi * (t - start + 0.5) / frames);
  }
};

// Bursts of fast motion, their number scaled to the sequence length (per 60 frames).
std::vector<Burst> PlanBursts(const SynthPresetParams& params, int T, Rng& rng) {
  std::vector<Burst> bursts;
  // Stochastic rounding of a rate in [min, max] per 60 frames: a 60-frame scene gets between
  // min_bursts and max_bursts bursts, and a preset with max_bursts = 0 (easy) gets none.
  const double per60 = rng.Uniform(params.min_bursts, params.max_bursts);
  const int count = static_cast<int>(std::floor(per60 * T / 60.0 + rng.Uniform()));
  for (int b = 0; b < count; ++b) {
    Burst burst;
    burst.frames =
        params.burst_min_frames +
        static_cast<int>(rng.UniformInt(params.burst_max_frames - params.burst_min_frames + 1));
    if (burst.frames + 1 > T) break;
    burst.start = 1 + static_cast<int>(rng.UniformInt(T - burst.frames));
    burst.peak_rad = rng.Uniform(params.burst_min_deg, params.burst_max_deg) * kDeg;
    burst.axis = RandomUnit(rng);
    const double a = rng.Uniform(0.0, 2.0 * kPi);
    burst.shift = params.burst_shift * rng.Uniform(0.5, 1.0) * Vec2(std::cos(a), std::sin(a));
    bursts.push_back(burst);
  }
  return bursts;
}

// Frames of full occlusion by the hand: a few episodes in some scenes.
std::vector<char> PlanFullOcclusion(const SynthPresetParams& params, int T, Rng& rng) {
  std::vector<char> full(T, 0);
  if (T >= params.full_min_frames + 4 && params.max_full_episodes > 0 &&
      rng.Uniform() < params.full_occlusion_scene_prob) {
    const int episodes = 1 + static_cast<int>(rng.UniformInt(params.max_full_episodes));
    for (int e = 0; e < episodes; ++e) {
      int len =
          params.full_min_frames +
          static_cast<int>(rng.UniformInt(params.full_max_frames - params.full_min_frames + 1));
      len = std::min(len, T - 4);
      const int start = 2 + static_cast<int>(rng.UniformInt(T - len - 3));
      for (int t = start; t < start + len; ++t) full[t] = 1;
    }
  }
  return full;
}

// The hand's schedule: its signals (drawn in this order) and full-occlusion frames.
struct HandSchedule {
  HandSchedule(const SynthPresetParams& params, int T, double pmin, double pmax, Rng& rng)
      : occ(rng, 0.5 * pmin, 0.8 * pmax),
        hand_dir(rng, pmin, 2 * pmax),
        hand_z(rng, pmin, pmax),
        tilt_x(rng, pmin, pmax),
        tilt_y(rng, pmin, pmax),
        hand_dir0(rng.Uniform(0.0, 2.0 * kPi)),
        full(PlanFullOcclusion(params, T, rng)) {}
  SmoothSignal occ, hand_dir, hand_z, tilt_x, tilt_y;
  double hand_dir0;
  std::vector<char> full;
};

// Frame t of the hand: the drive rises towards full-occlusion episodes so the hand arrives
// smoothly.
void AppendHandFrame(const SynthPresetParams& params, int t, int T, const HandSchedule& hand,
                     ScenePlan& plan) {
  const SmoothSignal &occ = hand.occ, &hand_dir = hand.hand_dir, &hand_z = hand.hand_z,
                     &tilt_x = hand.tilt_x, &tilt_y = hand.tilt_y;
  const std::vector<char>& full = hand.full;
  const double hand_dir0 = hand.hand_dir0;
  double drive = params.occlusion_bias + params.occlusion_amplitude * occ(t);
  int dist = T;
  for (int s = 0; s < T; ++s) {
    if (full[s]) dist = std::min(dist, std::abs(s - t));
  }
  if (dist > 0 && dist <= 3) drive = std::max(drive, 1.0 - 0.2 * dist);
  plan.occlusion_drive.push_back(std::min(drive, 1.0));
  plan.fully_occluded.push_back(full[t]);
  plan.hand_angle.push_back(hand_dir0 + 0.8 * hand_dir(t));
  plan.hand_depth.push_back(0.5 + 0.5 * std::tanh(hand_z(t)));
  plan.hand_tilt.push_back(Vec2(SoftClamp(6 * kDeg * tilt_x(t), 10 * kDeg),
                                SoftClamp(10 * kDeg * tilt_y(t), 15 * kDeg)));
}

}  // namespace

std::string_view SynthPresetName(SynthPreset preset) {
  switch (preset) {
    case SynthPreset::kEasy:
      return "easy";
    case SynthPreset::kMedium:
      return "medium";
    case SynthPreset::kHard:
      return "hard";
  }
  return "medium";
}

bool ParseSynthPreset(std::string_view name, SynthPreset* preset) {
  for (SynthPreset p : {SynthPreset::kEasy, SynthPreset::kMedium, SynthPreset::kHard}) {
    if (name == SynthPresetName(p)) {
      *preset = p;
      return true;
    }
  }
  return false;
}

SynthPresetParams PresetParams(SynthPreset preset) {
  SynthPresetParams p;  // medium
  switch (preset) {
    case SynthPreset::kEasy:
      p.rotation_deg = 1.0;
      p.translation_amplitude = 0.4;
      p.min_period = 80, p.max_period = 240;
      p.min_bursts = 0, p.max_bursts = 0;
      p.burst_shift = 0.0;
      p.camera_rotation_deg = 2.5;
      p.camera_translation_m = 0.025;
      p.occlusion_bias = -0.55, p.occlusion_amplitude = 0.7;
      p.max_occlusion = 0.3;
      p.full_occlusion_scene_prob = 0.0;
      p.max_full_episodes = 0;
      p.mask_noise_prob = 0.1;
      break;
    case SynthPreset::kMedium:
      break;
    case SynthPreset::kHard:
      p.rotation_deg = 4.0;
      p.translation_amplitude = 0.75;
      p.min_period = 30, p.max_period = 100;
      p.min_bursts = 2, p.max_bursts = 4;
      p.burst_min_deg = 15.0, p.burst_max_deg = 25.0;
      p.burst_min_frames = 4, p.burst_max_frames = 8;
      p.burst_shift = 0.1;
      p.camera_rotation_deg = 8.0;
      p.camera_translation_m = 0.08;
      p.occlusion_bias = 0.15, p.occlusion_amplitude = 0.9;
      p.max_occlusion = 0.7;
      p.full_occlusion_scene_prob = 1.0;
      p.max_full_episodes = 2;
      p.full_min_frames = 2, p.full_max_frames = 5;
      p.mask_noise_prob = 0.35;
      break;
  }
  return p;
}

ScenePlan MakeScenePlan(const SynthPresetParams& params, int frames, const PinholeCamera& camera,
                        double diameter_m, Rng& rng) {
  ScenePlan plan;
  const int T = std::max(frames, 0);
  const double pmin = params.min_period, pmax = params.max_period;

  const std::vector<Burst> bursts = PlanBursts(params, T, rng);

  // Object rotation: R_{t+1} = Exp(omega_t) R_t, omega in the camera frame (rad/frame).
  SmoothSignal wx(rng, 0.4 * pmin, 0.6 * pmax), wy(rng, 0.4 * pmin, 0.6 * pmax),
      wz(rng, 0.4 * pmin, 0.6 * pmax);
  const double base = params.rotation_deg * kDeg / std::sqrt(3.0);
  const double u1 = rng.Uniform(), u2 = rng.Uniform(), u3 = rng.Uniform();
  Mat3 rotation = RotationFromUniforms(u1, u2, u3);

  // Object position: image-plane normalised coordinates (x/z, y/z) and depth z.
  SmoothSignal px(rng, pmin, pmax), py(rng, pmin, pmax), pz(rng, pmin, pmax);
  const double limit_x = 0.32 * camera.width / camera.fx;
  const double limit_y = 0.32 * camera.height / camera.fy;
  const double z_mean = rng.Uniform(0.52, 0.72) + 0.3 * (diameter_m - 0.16);
  const double z_amp = rng.Uniform(0.06, 0.12);

  // Camera: orientation and position excursions about a per-scene base pose.
  SmoothSignal cr[3] = {SmoothSignal(rng, 1.5 * pmin, 2 * pmax),
                        SmoothSignal(rng, 1.5 * pmin, 2 * pmax),
                        SmoothSignal(rng, 1.5 * pmin, 2 * pmax)};
  SmoothSignal ct[3] = {SmoothSignal(rng, 1.5 * pmin, 2 * pmax),
                        SmoothSignal(rng, 1.5 * pmin, 2 * pmax),
                        SmoothSignal(rng, 1.5 * pmin, 2 * pmax)};
  const Vec3 cam_base_angles(rng.Uniform(-4, 4) * kDeg, rng.Uniform(-8, 8) * kDeg, 0.0);

  // Hand schedule.
  const HandSchedule hand(params, T, pmin, pmax, rng);

  for (int t = 0; t < T; ++t) {
    // Position.
    Vec2 n(params.translation_amplitude * limit_x * px(t),
           params.translation_amplitude * limit_y * py(t));
    double zc = z_mean + z_amp * pz(t);
    for (const Burst& b : bursts) {
      n += b.shift * b.Shake(t);
      zc += 0.3 * b.shift.x() * b.Shake(t);
    }
    n = Vec2(SoftClamp(n.x(), limit_x), SoftClamp(n.y(), limit_y));
    const double z = 0.65 + SoftClamp(zc - 0.65, 0.25);  // centre within (0.4, 0.9) m
    Sim3d cam_from_obj;
    cam_from_obj.rotation = rotation;
    cam_from_obj.translation = Vec3(n.x() * z, n.y() * z, z);
    plan.cam_from_obj.push_back(cam_from_obj);

    // Advance the rotation to t + 1.
    Vec3 omega = base * Vec3(wx(t), wy(t), wz(t));
    for (const Burst& b : bursts) omega += b.peak_rad * b.Profile(t + 1) * b.axis;
    const double speed = omega.norm();
    const double cap = params.max_speed_deg * kDeg;
    if (speed > cap) omega *= cap / speed;
    rotation = ProjectToSo3(So3Exp(omega) * rotation);

    // Camera.
    const double rot_amp = params.camera_rotation_deg * kDeg;
    const Vec3 angles = cam_base_angles + Vec3(SoftClamp(rot_amp * cr[0](t), 12 * kDeg),
                                               SoftClamp(rot_amp * cr[1](t), 12 * kDeg),
                                               SoftClamp(0.5 * rot_amp * cr[2](t), 8 * kDeg));
    Sim3d world_from_cam;
    world_from_cam.rotation = So3Exp(angles);
    for (int k = 0; k < 3; ++k) {
      world_from_cam.translation[k] = SoftClamp(params.camera_translation_m * ct[k](t), 0.12);
    }
    plan.world_from_cam.push_back(world_from_cam);

    AppendHandFrame(params, t, T, hand, plan);
    int noise = 0;
    if (rng.Uniform() < params.mask_noise_prob) {
      noise = (rng.Uniform() < 0.5 ? -1 : 1) * (1 + static_cast<int>(rng.UniformInt(2)));
    }
    plan.mask_noise.push_back(static_cast<char>(noise));
  }
  return plan;
}

double RotationSpeedDeg(const ScenePlan& plan, int t) {
  if (t <= 0 || t >= plan.size()) return 0.0;
  return GeodesicDistanceSo3(plan.cam_from_obj[t].rotation, plan.cam_from_obj[t - 1].rotation) /
         kDeg;
}

}  // namespace grcpose
