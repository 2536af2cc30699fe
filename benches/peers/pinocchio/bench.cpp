// Pinocchio's rnea, crba and aba, and the derivatives of rnea and aba, on
// the open-tree equivalent of quadtail's models, for
// benches/peers/pinocchio.sh (side by side with `loop_calls`): a
// free-flyer torso, four legs of three revolute joints, and the tail; the
// feet are free (quadtail pins them, a closed chain Pinocchio's plain
// algorithms do not solve). Prints the mean ns per call, as loop_calls does.
//
// usage: pin_bench pendulum|usrt rnea|crba|aba|rnea_derivatives|aba_derivatives CALLS
//
// rnea_derivatives is computeRNEADerivatives(model, data, q, v, a, ∂τ/∂q,
// ∂τ/∂v, ∂τ/∂a) and aba_derivatives computeABADerivatives(model, data, q, v,
// τ, ∂q̈/∂q, ∂q̈/∂v, ∂q̈/∂τ), into matrices allocated once (Pinocchio 4.x;
// ∂τ/∂a = M and ∂q̈/∂τ = M⁻¹ come with them, upper triangles only).
//
// Built header-only, as CMake's pinocchio::pinocchio_headers target: without
// PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION (which pinocchio::pinocchio_default
// adds, and which alone turns on the `extern template` declarations of
// libpinocchio_default's precompiled double instances), so every algorithm
// is instantiated here, with this file's -march=native; the binary links no
// Pinocchio library.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#ifdef PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
#error "would take rnea, crba, aba precompiled from libpinocchio_default"
#endif

using pinocchio::Inertia;
using pinocchio::JointIndex;
using pinocchio::Model;
using pinocchio::SE3;
using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

namespace {

// models/*.toml, [quadruped] (the same in pendulum.toml and usrt.toml)
constexpr double torso_width = 0.3, torso_length = 0.5, torso_mass = 12.0;
constexpr double thigh_length = 0.25, shank_length = 0.25;
constexpr double thigh_mass = 1.2, shank_mass = 1.2;
const Vector3d tail_base(0.0, -0.25, 0.0);
// models/pendulum.toml, [tail]
constexpr double pt_length = 0.48, pt_mass = 1.0;
// models/usrt.toml, [tail] and [tail.link]
constexpr int usrt_joints = 6;
constexpr double usrt_spacing = 0.08, usrt_com = 0.0466, usrt_mass = 0.17;
const Vector3d usrt_inertia(17.41e-5, 8.3e-5, 16.6e-5);

constexpr int n_states = 64;

SE3 at(const Vector3d & p) { return SE3(Matrix3d::Identity(), p); }

// An ideal bar from the joint along `dir` (a unit axis, ±e_k): COM at its
// middle, m·L²/12 about the two axes across it, none about its own (as
// quadtail's Bar).
Inertia bar(double m, double len, const Vector3d & dir) {
  Vector3d across = Vector3d::Ones() - dir.cwiseAbs();
  return Inertia(m, dir * (len / 2), (m * len * len / 12 * across).asDiagonal().toDenseMatrix());
}

// A revolute joint with finite limits, so that randomConfiguration can draw it.
template<typename J>
JointIndex revolute(Model & model, JointIndex parent, const SE3 & at, const char * name,
                    double lo, double hi) {
  const JointIndex j = model.addJoint(parent, J(), at, name);
  model.lowerPositionLimit[model.idx_qs[j]] = lo;
  model.upperPositionLimit[model.idx_qs[j]] = hi;
  return j;
}

Model build(bool usrt) {
  Model model;
  model.gravity.linear(Vector3d(0, 0, -9.8));
  // the torso: box inertia diag(D_l², D_w², D_l² + D_w²)·m_b/12 (docs/model.md)
  const JointIndex torso = model.addJoint(0, pinocchio::JointModelFreeFlyer(), SE3::Identity(), "torso");
  const double w2 = torso_width * torso_width, l2 = torso_length * torso_length;
  model.appendBodyToJoint(
    torso, Inertia(torso_mass, Vector3d::Zero(), Vector3d(l2, w2, l2 + w2).asDiagonal().toDenseMatrix() * (torso_mass / 12)));
  // free-flyer translation drawn in [-1, 1] m (the quaternion is drawn uniformly)
  model.lowerPositionLimit.head<3>().setConstant(-1);
  model.upperPositionLimit.head<3>().setConstant(1);
  const double pi = 3.141592653589793;
  const Vector3d down(0, 0, -1), back(0, -1, 0);
  // legs at the torso corners a_i = (√2/2)[D_w cos ε_i, D_l sin ε_i, 0], ε_i = 90°·i − 45°
  // (crates/model/src/quadruped.rs): θ_ha about y, θ_hb about the rotated x,
  // the knee about the same x; thigh and shank hang along −z at zero
  const double sx[4] = {1, -1, -1, 1}, sy[4] = {1, 1, -1, -1};
  for (int i = 0; i < 4; ++i) {
    const std::string n = std::to_string(i + 1);
    const Vector3d hip(sx[i] * torso_width / 2, sy[i] * torso_length / 2, 0);
    JointIndex j = revolute<pinocchio::JointModelRY>(model, torso, at(hip), ("ha" + n).c_str(), -pi / 2, pi / 2);
    j = revolute<pinocchio::JointModelRX>(model, j, SE3::Identity(), ("hb" + n).c_str(), -pi / 2, pi / 2);
    model.appendBodyToJoint(j, bar(thigh_mass, thigh_length, down));
    j = revolute<pinocchio::JointModelRX>(model, j, at(thigh_length * down), ("k" + n).c_str(), -pi, 0);
    model.appendBodyToJoint(j, bar(shank_mass, shank_length, down));
  }
  if (!usrt) {
    // PT (tail/pendulum.rs): Rx(θ_ta)·Rz(θ_tb) at T, one bar along −y
    JointIndex j = revolute<pinocchio::JointModelRX>(model, torso, at(tail_base), "ta", -1, 1);
    j = revolute<pinocchio::JointModelRZ>(model, j, SE3::Identity(), "tb", -1, 1);
    model.appendBodyToJoint(j, bar(pt_mass, pt_length, back));
  } else {
    // USRT (tail/usrt.rs): joint i = Rx(φ_i)·Rz(θ_i) at J_i, J_{i+1} = J_i − L_J2J·y_i,
    // the link's COM at −L_J2C·y_i with its diagonal inertia there
    JointIndex j = torso;
    for (int i = 0; i < usrt_joints; ++i) {
      const std::string n = std::to_string(i + 1);
      const Vector3d p = i == 0 ? tail_base : Vector3d(usrt_spacing * back);
      j = revolute<pinocchio::JointModelRX>(model, j, at(p), ("phi" + n).c_str(), -1, 1);
      j = revolute<pinocchio::JointModelRZ>(model, j, SE3::Identity(), ("theta" + n).c_str(), -1, 1);
      model.appendBodyToJoint(j, Inertia(usrt_mass, usrt_com * back, usrt_inertia.asDiagonal().toDenseMatrix()));
    }
  }
  return model;
}

// Tells the compiler that the pointed-to memory is read and written here, so
// it can neither hoist the calls out of the loop nor drop their results.
inline void escape(const void * p) { asm volatile("" : : "g"(p) : "memory"); }

// Mean ns per call of `call(k)` over CALLS calls cycling through the states.
template<typename F>
double time(long calls, F call) {
  const auto start = std::chrono::steady_clock::now();
  for (long i = 0; i < calls; ++i) call(int(i % n_states));
  const std::chrono::duration<double, std::nano> t = std::chrono::steady_clock::now() - start;
  return t.count() / double(calls);
}

int usage() {
  std::fprintf(stderr,
               "usage: pin_bench pendulum|usrt rnea|crba|aba|rnea_derivatives|aba_derivatives CALLS\n");
  return 2;
}

} // namespace

int main(int argc, char ** argv) {
  if (argc != 4) return usage();
  const std::string tail = argv[1], fn = argv[2];
  char * end = nullptr;
  const long calls = std::strtol(argv[3], &end, 10);
  const bool known = fn == "rnea" || fn == "crba" || fn == "aba" || fn == "rnea_derivatives" ||
                     fn == "aba_derivatives";
  if ((tail != "pendulum" && tail != "usrt") || !known || *end != '\0' || end == argv[3] ||
      calls <= 0)
    return usage();
  const Model model = build(tail == "usrt");
  // 6 (torso) + 12 (legs) + 2 (PT) or 12 (USRT); quadtail's own n is 8 or 18
  const int nv_expected = tail == "usrt" ? 30 : 20;
  if (model.nv != nv_expected || model.nq != nv_expected + 1) {
    std::fprintf(stderr, "pin_bench: nv = %d, nq = %d; expected %d, %d\n", model.nv, model.nq,
                 nv_expected, nv_expected + 1);
    return 1;
  }
  pinocchio::Data data(model);

  // 64 states, a fixed seed: Pinocchio's and Eigen's Random draw from std::rand
  std::srand(7);
  const int n = n_states;
  std::vector<VectorXd> q(n), v(n), a(n), tau(n);
  for (int k = 0; k < n; ++k) {
    q[k] = pinocchio::randomConfiguration(model);
    v[k] = VectorXd::Random(model.nv);
    a[k] = VectorXd::Random(model.nv);
    tau[k] = VectorXd::Random(model.nv);
  }

  // one consistency check before timing: M·aba(q, v, τ) + nle(q, v) = τ
  {
    pinocchio::crba(model, data, q[0]);
    Eigen::MatrixXd m = data.M;
    m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
    const VectorXd qdd = pinocchio::aba(model, data, q[0], v[0], tau[0]);
    const VectorXd nle = pinocchio::rnea(model, data, q[0], v[0], VectorXd::Zero(model.nv));
    const double err = (m * qdd + nle - tau[0]).norm();
    if (!(err < 1e-9 * (1 + tau[0].norm()))) {
      std::fprintf(stderr, "pin_bench: M·aba + nle − τ = %g\n", err);
      return 1;
    }
  }

  // and of the derivatives, by central differences in v (where the tangent
  // and the coordinates agree): ∂τ/∂v of rnea, ∂q̈/∂v of aba
  MatrixXd d_q = MatrixXd::Zero(model.nv, model.nv), d_v = d_q, d_a = d_q;
  {
    pinocchio::computeRNEADerivatives(model, data, q[0], v[0], a[0], d_q, d_v, d_a);
    MatrixXd e_q = MatrixXd::Zero(model.nv, model.nv), e_v = e_q, e_t = e_q;
    pinocchio::computeABADerivatives(model, data, q[0], v[0], tau[0], e_q, e_v, e_t);
    const double h = 1e-6;
    double worst = 0;
    for (int j = 0; j < model.nv; ++j) {
      VectorXd vp = v[0], vm = v[0];
      vp[j] += h, vm[j] -= h;
      // copies: rnea and aba return references into `data`
      const VectorXd rp = pinocchio::rnea(model, data, q[0], vp, a[0]);
      const VectorXd rm = pinocchio::rnea(model, data, q[0], vm, a[0]);
      const VectorXd ap = pinocchio::aba(model, data, q[0], vp, tau[0]);
      const VectorXd am = pinocchio::aba(model, data, q[0], vm, tau[0]);
      const VectorXd fd_rnea = (rp - rm) / (2 * h), fd_aba = (ap - am) / (2 * h);
      worst = std::max(worst, (fd_rnea - d_v.col(j)).norm() / (1 + fd_rnea.norm()));
      worst = std::max(worst, (fd_aba - e_v.col(j)).norm() / (1 + fd_aba.norm()));
    }
    if (!(worst < 1e-5)) {
      std::fprintf(stderr, "pin_bench: the derivatives differ from central differences by %g\n", worst);
      return 1;
    }
  }

  double ns;
  if (fn == "rnea_derivatives")
    ns = time(calls, [&](int k) {
      escape(q[k].data()), escape(v[k].data()), escape(a[k].data());
      pinocchio::computeRNEADerivatives(model, data, q[k], v[k], a[k], d_q, d_v, d_a);
      escape(d_q.data()), escape(d_v.data()), escape(d_a.data());
    });
  else if (fn == "aba_derivatives")
    ns = time(calls, [&](int k) {
      escape(q[k].data()), escape(v[k].data()), escape(tau[k].data());
      pinocchio::computeABADerivatives(model, data, q[k], v[k], tau[k], d_q, d_v, d_a);
      escape(d_q.data()), escape(d_v.data()), escape(d_a.data());
    });
  else if (fn == "rnea")
    ns = time(calls, [&](int k) {
      escape(q[k].data()), escape(v[k].data()), escape(a[k].data());
      escape(pinocchio::rnea(model, data, q[k], v[k], a[k]).data());
    });
  else if (fn == "crba")
    // as users call it: it fills data.M's upper triangle only (Pinocchio ≥ 3;
    // the free-flyer's 6×6 block in full)
    ns = time(calls, [&](int k) {
      escape(q[k].data());
      escape(pinocchio::crba(model, data, q[k]).data());
    });
  else
    ns = time(calls, [&](int k) {
      escape(q[k].data()), escape(v[k].data()), escape(tau[k].data());
      escape(pinocchio::aba(model, data, q[k], v[k], tau[k]).data());
    });
  std::printf("%s %s: %.1f ns/call\n", tail.c_str(), fn.c_str(), ns);
  return 0;
}
