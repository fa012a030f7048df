// The compiled assembly of the controller's QP (ocra_drake.controllers.kernel).
//
// One call per tick writes, from the model quantities of that tick (packed by the
// Python side into one flat input buffer), the rows of every task and constraint the
// kernel implements, the formulation's elimination (S, s) and the regularization into
// the numpy buffers of the Python assembler (QpMatrices, TaskRows, Formulation), in the
// same layout: the Python terms stay the readable reference of every row (a test
// compares both on every type). No Drake header is used: the inputs are the arrays
// pydrake computes (mass matrix, Jacobians, bias terms).

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MapM = Eigen::Map<RowMatrix>;
using MapCM = Eigen::Map<const RowMatrix>;
using MapV = Eigen::Map<Eigen::VectorXd>;
using MapCV = Eigen::Map<const Eigen::VectorXd>;
using Mat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using Vec3 = Eigen::Vector3d;
using IntVec = std::vector<int>;

constexpr double kInf = std::numeric_limits<double>::infinity();

enum Formulation { kFull = 0, kAccForce = 1, kReduced = 2 };

// A numpy float64 array held by the kernel (its memory stays valid while the kernel lives).
struct Buffer {
  py::array_t<double, py::array::c_style> array;
  double* data = nullptr;
  Buffer() = default;
  explicit Buffer(py::handle object) {
    if (!py::array_t<double, py::array::c_style>::check_(object)) {
      throw std::invalid_argument("kernel buffers must be C-contiguous float64 numpy arrays");
    }
    array = py::reinterpret_borrow<py::array_t<double, py::array::c_style>>(object);
    data = array.mutable_data();
  }
};

IntVec ints(const py::dict& d, const char* key) {
  return d.contains(key) ? d[key].cast<IntVec>() : IntVec{};
}
double real(const py::dict& d, const char* key) { return d[key].cast<double>(); }
int integer(const py::dict& d, const char* key) { return d[key].cast<int>(); }
std::vector<double> reals(const py::dict& d, const char* key) {
  return d[key].cast<std::vector<double>>();
}

// Where a constraint goes: rows of A (start, count) or variable bounds (z indices).
struct Placement {
  int row = -1;          // first row in A, or -1
  int count = 0;         // number of rows
  IntVec bounds;         // z indices when the constraint is variable bounds
  bool sharer = false;   // rows written by another constraint: intersect the bounds only
  static Placement from(const py::dict& d) {
    Placement p;
    p.row = integer(d, "row");
    p.count = integer(d, "count");
    p.bounds = ints(d, "bounds");
    p.sharer = d.contains("sharer") && d["sharer"].cast<bool>();
    return p;
  }
};

class Kernel;

struct Term {
  virtual ~Term() = default;
  // Before the equation of motion (the contacts' Jacobians it reads).
  virtual void kinematics(Kernel&) {}
  virtual void run(Kernel&) = 0;
};

class Kernel {
 public:
  // Sizes and the layout of z.
  int nv = 0, na = 0, nz = 0, form = kFull, dv0 = -1, tau0 = -1;
  IntVec actuated, unactuated, fb_rows;
  std::vector<std::pair<int, int>> forces;  // (z start, size) of each force block
  RowMatrix B;
  // Inputs and outputs (numpy buffers).
  Buffer input, H, g, A, lower, upper, var_lower, var_upper, TA, tb, tactive, S, s;
  int m = 0, mt = 0, ne = 0, oM = 0, on = 0;
  // Regularization.
  Eigen::VectorXd reg_diag;
  double elim_reg = 0.0, force_weight = 0.0;
  bool internal = false;
  int f0 = 0, f1 = 0;
  // Scratch: each force block's Jacobian (size × nv), its floating-base columns.
  std::vector<RowMatrix> jacobians;
  std::vector<std::unique_ptr<Term>> terms;
  Eigen::LLT<Eigen::MatrixXd> llt;

  const double* in() const { return input.data; }
  MapCM M() const { return MapCM(input.data + oM, nv, nv); }
  MapCV n() const { return MapCV(input.data + on, nv); }
  MapM Amat() { return MapM(A.data, m, nz); }
  MapM TAmat() { return MapM(TA.data, mt, nz); }
  MapM Smat() { return MapM(S.data, ne, nz); }
  MapV svec() { return MapV(s.data, ne); }

  // Writes Σ rows of a block-sparse constraint into out (k × nz) and returns the shift
  // (Σ A_b s_b over eliminated blocks), as the Python assembler's _map: `dv`/`tau`
  // blocks map through S when eliminated; force blocks are always slices of z.
  template <typename Out>
  void map_dv(const Eigen::Ref<const RowMatrix>& Adv, Out&& out, Eigen::VectorXd* shift) {
    if (dv0 >= 0) {
      out.middleCols(dv0, nv) += Adv;
    } else {  // reduced: ν̇ = S z + s
      out.noalias() += Adv * Smat();
      if (shift) *shift += Adv * svec();
    }
  }
  template <typename Out>
  void map_tau(const Eigen::Ref<const RowMatrix>& Atau, Out&& out, Eigen::VectorXd* shift) {
    if (tau0 >= 0) {
      out.middleCols(tau0, na) += Atau;
    } else {  // acc-force: τ = S z + s
      out.noalias() += Atau * Smat();
      if (shift) *shift += Atau * svec();
    }
  }

  void bound_rows(const Placement& p, const Eigen::Ref<const Eigen::VectorXd>& lo,
                  const Eigen::Ref<const Eigen::VectorXd>& up) {
    if (p.sharer) {
      for (int i = 0; i < p.count; ++i) {
        lower.data[p.row + i] = std::max(lower.data[p.row + i], lo[i]);
        upper.data[p.row + i] = std::min(upper.data[p.row + i], up[i]);
      }
      return;
    }
    for (int i = 0; i < p.count; ++i) {
      lower.data[p.row + i] = lo[i];
      upper.data[p.row + i] = up[i];
    }
  }

  void var_bounds(const IntVec& index, const Eigen::Ref<const Eigen::VectorXd>& lo,
                  const Eigen::Ref<const Eigen::VectorXd>& up) {
    for (size_t i = 0; i < index.size(); ++i) {
      const int k = index[i];
      var_lower.data[k] = std::max(var_lower.data[k], lo[i]);
      var_upper.data[k] = std::min(var_upper.data[k], up[i]);
    }
  }

  int run();
  void regularize();
};

// ----- the equation of motion (and the formulation's elimination) ------------------------------
struct Dynamics : Term {
  Placement rows;  // full: nv rows; acc-force: the unactuated rows; reduced: none
  IntVec kept;
  void run(Kernel& k) override {
    const auto M = k.M();
    const auto n = k.n();
    const int nv = k.nv;
    if (k.form == kAccForce) {
      // Actuated rows: τ = M_a ν̇ + n_a − Σ J_aᵀ f  (S z + s).
      auto S = k.Smat();
      auto s = k.svec();
      S.setZero();
      for (int i = 0; i < k.na; ++i) {
        const int r = k.actuated[i];
        S.row(i).segment(k.dv0, nv) = M.row(r);
        s[i] = n[r];
      }
      for (size_t b = 0; b < k.forces.size(); ++b) {
        const auto& J = k.jacobians[b];
        const int z0 = k.forces[b].first, size = k.forces[b].second;
        for (int i = 0; i < k.na; ++i) S.row(i).segment(z0, size) = -J.col(k.actuated[i]).transpose();
      }
    } else if (k.form == kReduced) {
      // M ν̇ = B τ + Σ Jᵀ f − n.
      RowMatrix rhs = RowMatrix::Zero(nv, k.nz + 1);
      rhs.middleCols(k.tau0, k.na) = k.B;
      for (size_t b = 0; b < k.forces.size(); ++b) {
        rhs.middleCols(k.forces[b].first, k.forces[b].second) = k.jacobians[b].transpose();
      }
      rhs.col(k.nz) = -n;
      Eigen::MatrixXd Mdense = M;
      Eigen::LLT<Eigen::MatrixXd> chol(Mdense);
      Eigen::MatrixXd solved = chol.solve(Eigen::MatrixXd(rhs));
      k.Smat() = solved.leftCols(k.nz);
      k.svec() = solved.col(k.nz);
      return;
    }
    // The kept rows: [M, −B, −Jᵀ] = −n in z.
    auto A = k.Amat();
    for (size_t i = 0; i < kept.size(); ++i) {
      const int r = kept[i];
      auto row = A.row(rows.row + i);
      row.setZero();
      row.segment(k.dv0, nv) = M.row(r);
      if (k.tau0 >= 0) row.segment(k.tau0, k.na) = -k.B.row(r);
      for (size_t b = 0; b < k.forces.size(); ++b) {
        row.segment(k.forces[b].first, k.forces[b].second) = -k.jacobians[b].col(r).transpose();
      }
      k.lower.data[rows.row + i] = -n[r];
      k.upper.data[rows.row + i] = -n[r];
    }
  }
};

// ----- a constant constraint on one block (the torque limits) ------------------------------------
struct Fixed : Term {
  Placement where;
  int block = 0;  // 0: ν̇, 1: τ, 2+i: force block i
  RowMatrix Ab;
  Eigen::VectorXd lo, up;
  void run(Kernel& k) override {
    const bool identity = (block == 0 && k.dv0 >= 0) || (block == 1 && k.tau0 >= 0) || block >= 2;
    if (!where.bounds.empty() && identity) {
      k.var_bounds(where.bounds, lo, up);
      return;
    }
    auto rows = k.Amat().middleRows(where.row, where.count);
    if (where.sharer) {
      k.bound_rows(where, lo, up);
      return;
    }
    rows.setZero();
    Eigen::VectorXd shift = Eigen::VectorXd::Zero(where.count);
    if (block == 0) {
      k.map_dv(Ab, rows, &shift);
    } else if (block == 1) {
      k.map_tau(Ab, rows, &shift);
    } else {
      rows.middleCols(k.forces[block - 2].first, k.forces[block - 2].second) = Ab;
    }
    k.bound_rows(where, lo - shift, up - shift);
  }
};

// ----- joint limits: the bounds themselves (as joint_position_limits.py / _velocity_limits.py) ----
// numpy's minimum/maximum: NaN propagates.
inline double nmin(double a, double b) { return (std::isnan(a) || std::isnan(b)) ? NAN : std::min(a, b); }
inline double nmax(double a, double b) { return (std::isnan(a) || std::isnan(b)) ? NAN : std::max(a, b); }

enum Integration { kBoth = 0, kExact = 1, kSemiImplicit = 2 };

// Braking decelerations of every actuated joint (braking_decelerations): [planned+, planned−,
// maximal+, maximal−], each na long.
struct Braking {
  IntVec k, vk, vi, starts;  // the chain's pairs, then the carriers' (starts shifted)
  IntVec velocity_indices;   // of the actuated joints, τ order
  Eigen::VectorXd tau_min, tau_max;
  double fraction = 0.5, minimum = 1.0;
  int na = 0;
  void compute(const Kernel& kern, Eigen::VectorXd out[4]) const {
    const auto M = kern.M();
    const auto n = kern.n();
    const double tiny = 1e-12 * M.cwiseAbs().maxCoeff();
    const int groups = static_cast<int>(starts.size());
    const int pairs = static_cast<int>(k.size());
    Eigen::VectorXd bound[2] = {Eigen::VectorXd(groups), Eigen::VectorXd(groups)};
    for (int gidx = 0; gidx < groups; ++gidx) {
      const int begin = starts[gidx];
      const int end = gidx + 1 < groups ? starts[gidx + 1] : pairs;
      double best[2] = {kInf, kInf};
      bool first = true;
      for (int p = begin; p < std::max(end, begin + 1); ++p) {
        const double mp = M(vk[p], vi[p]);
        const double magnitude = std::abs(mp);
        const double nk = n[velocity_indices[k[p]]];
        const double down = nk - tau_min[k[p]], up = tau_max[k[p]] - nk;
        const bool raising = mp < 0.0;
        double ratio[2];
        if (magnitude > tiny) {
          ratio[0] = (raising ? up : down) / magnitude;
          ratio[1] = (raising ? down : up) / magnitude;
        } else {
          ratio[0] = ratio[1] = kInf;
        }
        for (int d = 0; d < 2; ++d) best[d] = first ? ratio[d] : nmin(best[d], ratio[d]);
        first = false;
      }
      for (int d = 0; d < 2; ++d) bound[d][gidx] = nmax(fraction * best[d], minimum);
    }
    out[0] = bound[0].head(na);  // planned +
    out[1] = bound[1].head(na);  // planned −
    out[2] = bound[0].tail(na);  // maximal +
    out[3] = bound[1].tail(na);  // maximal −
  }
};

Braking braking_of(const py::dict& d) {
  Braking b;
  b.k = ints(d, "pair_k");
  b.vk = ints(d, "pair_vk");
  b.vi = ints(d, "pair_vi");
  b.starts = ints(d, "pair_starts");
  b.velocity_indices = ints(d, "velocity_indices");
  const auto lo = reals(d, "tau_min"), hi = reals(d, "tau_max");
  b.tau_min = Eigen::Map<const Eigen::VectorXd>(lo.data(), lo.size());
  b.tau_max = Eigen::Map<const Eigen::VectorXd>(hi.data(), hi.size());
  b.fraction = real(d, "fraction");
  b.minimum = real(d, "minimum");
  b.na = static_cast<int>(lo.size());
  return b;
}

double position_bound(double d, double w, double dt, int integration) {
  const double room = d - dt * w;
  if (integration == kExact) return 2.0 * room / (dt * dt);
  if (integration == kSemiImplicit) return room / (dt * dt);
  return nmin(2.0 * room, room) / (dt * dt);
}

double viability_bound(double d, double w, double dt, double A, int integration) {
  double result = kInf;
  bool have = false;
  if (integration == kExact || integration == kBoth) {
    const double position = position_bound(d, w, dt, kExact);
    const double disc = A * A * dt * dt - 4.0 * A * dt * w + 8.0 * A * d;
    const double root =
        (-2.0 * dt * w - A * dt * dt + dt * std::sqrt(nmax(disc, 0.0))) / (2.0 * dt * dt);
    const bool can_rest = d - 0.5 * dt * w > 0.0;
    result = can_rest ? nmin(position, root) : position;
    have = true;
  }
  if (integration == kSemiImplicit || integration == kBoth) {
    const double position = position_bound(d, w, dt, kSemiImplicit);
    const double ww = -A * dt + std::sqrt(A * A * dt * dt + 2.0 * A * nmax(d, 0.0));
    const double semi = d >= 0.0 ? nmin(position, (ww - w) / dt) : position;
    result = have ? nmin(result, semi) : semi;
  }
  return result;
}

double stopping_deceleration(double d, double w) {
  if (!(w > 0.0)) return 0.0;
  return d > 0.0 ? w * w / (2.0 * d) : kInf;
}

double ocra_bound(double d, double w, double h) {
  const bool inside = w > 0.0 && d > 0.0 && d < 0.5 * h * w;
  return inside ? -(w * w) / (2.0 * d) : 2.0 * (d - h * w) / (h * h);
}

// The joints' predicted state (predicted_joint_state): (q_exact, q_semi, v).
void predict(const double* q0, const double* v0, const double* flight, int D, int m, double dt,
             Eigen::VectorXd& q_exact, Eigen::VectorXd& q_semi, Eigen::VectorXd& v) {
  q_exact = MapCV(q0, m);
  q_semi = q_exact;
  v = MapCV(v0, m);
  for (int r = 0; r < D; ++r) {
    for (int j = 0; j < m; ++j) {
      double a = flight[r * m + j];
      if (!std::isfinite(a)) a = 0.0;
      q_exact[j] = q_exact[j] + dt * v[j] + 0.5 * dt * dt * a;
      v[j] = v[j] + dt * a;
      q_semi[j] = q_semi[j] + dt * v[j];
    }
  }
}

// Rows M_jj ν̇_j ∈ M_jj [lower_j, upper_j] of joints vidx.
void write_inertia_rows(Kernel& k, const Placement& where, const IntVec& vidx,
                        const Eigen::VectorXd& lower_a, const Eigen::VectorXd& upper_a) {
  const int count = static_cast<int>(vidx.size());
  const auto M = k.M();
  Eigen::VectorXd lo(count), up(count);
  for (int j = 0; j < count; ++j) {
    const double inertia = M(vidx[j], vidx[j]);
    lo[j] = inertia * lower_a[j];
    up[j] = inertia * upper_a[j];
  }
  if (where.sharer) {
    k.bound_rows(where, lo, up);
    return;
  }
  auto rows = k.Amat().middleRows(where.row, count);
  rows.setZero();
  if (k.dv0 >= 0) {
    for (int j = 0; j < count; ++j) rows(j, k.dv0 + vidx[j]) = M(vidx[j], vidx[j]);
    k.bound_rows(where, lo, up);
    return;
  }
  RowMatrix Adv = RowMatrix::Zero(count, k.nv);
  for (int j = 0; j < count; ++j) Adv(j, vidx[j]) = M(vidx[j], vidx[j]);
  Eigen::VectorXd shift = Eigen::VectorXd::Zero(count);
  k.map_dv(Adv, rows, &shift);
  k.bound_rows(where, lo - shift, up - shift);
}

struct JointLimitsCommon {
  Placement where;
  IntVec vidx, joints;  // velocity index and τ index of each constrained joint
  int in_q = 0, in_v = 0, in_flight = 0, flight_rows = 0;
  double dt = 1e-3;
  Braking braking;
};

struct JointPositionLimits : Term, JointLimitsCommon {
  Eigen::VectorXd q_upper, q_lower, v_lower, v_upper;  // (scaled velocity limits)
  int integration = kBoth;
  bool viability = true;
  double horizon = 0.01;
  void run(Kernel& k) override {
    const int m = static_cast<int>(joints.size());
    Eigen::VectorXd q_exact, q_semi, v;
    predict(k.in() + in_q, k.in() + in_v, k.in() + in_flight, flight_rows, m, dt, q_exact,
            q_semi, v);
    Eigen::VectorXd A[4];
    braking.compute(k, A);
    Eigen::VectorXd lower(m), upper(m);
    for (int j = 0; j < m; ++j) {
      double bounds[2];
      for (int side = 0; side < 2; ++side) {  // 0: the upper limit; 1: the lower, mirrored
        double q_side;
        if (integration == kExact) {
          q_side = q_exact[j];
        } else if (integration == kSemiImplicit) {
          q_side = q_semi[j];
        } else {
          q_side = side == 0 ? nmax(q_exact[j], q_semi[j]) : nmin(q_exact[j], q_semi[j]);
        }
        const double d = side == 0 ? q_upper[j] - q_side : -q_lower[j] + q_side;
        const double w = side == 0 ? v[j] : -v[j];
        const double maximal = A[side == 0 ? 2 : 3][joints[j]];
        double bound;
        if (viability) {
          const double planned = A[side == 0 ? 0 : 1][joints[j]];
          const double brake = nmin(nmax(planned, stopping_deceleration(d, w)), maximal);
          bound = viability_bound(d, w, dt, brake, integration);
        } else {
          bound = nmin(ocra_bound(d, w, horizon), position_bound(d, w, dt, integration));
        }
        const double w_limit = side == 0 ? v_lower[j] : -v_upper[j];
        bounds[side] = nmax(bound, nmax(-maximal, (w_limit - w) / dt));
      }
      upper[j] = bounds[0];
      lower[j] = -bounds[1];
      if (lower[j] > upper[j]) {  // the side that opposes the velocity wins
        if (v[j] >= 0.0) {
          lower[j] = upper[j];
        } else {
          upper[j] = lower[j];
        }
      }
    }
    write_inertia_rows(k, where, vidx, lower, upper);
  }
};

struct JointVelocityLimits : Term, JointLimitsCommon {
  Eigen::VectorXd v_lower, v_upper;  // scaled
  void run(Kernel& k) override {
    const int m = static_cast<int>(joints.size());
    Eigen::VectorXd q_exact, q_semi, v;
    predict(k.in() + in_q, k.in() + in_v, k.in() + in_flight, flight_rows, m, dt, q_exact,
            q_semi, v);
    Eigen::VectorXd A[4];
    braking.compute(k, A);
    Eigen::VectorXd lower(m), upper(m);
    for (int j = 0; j < m; ++j) {
      upper[j] = nmax((v_upper[j] - v[j]) / dt, -A[2][joints[j]]);
      lower[j] = nmin((v_lower[j] - v[j]) / dt, A[3][joints[j]]);
    }
    write_inertia_rows(k, where, vidx, lower, upper);
  }
};

// ----- contacts ----------------------------------------------------------------------------------
Mat3 mat3(const double* p) { return Eigen::Map<const Mat3>(p); }
Vec3 vec3(const double* p) { return Eigen::Map<const Vec3>(p); }

// Log map of a rotation matrix: the rotation vector (angle · axis), as Drake's
// RotationMatrix::ToAngleAxis (Eigen's AngleAxis of the matrix).
Vec3 rotation_vector(const Mat3& R) {
  const Eigen::Matrix3d matrix = R;
  const Eigen::AngleAxisd aa(matrix);
  return aa.angle() * aa.axis();
}

// Rows G_C (facets × 3, unit) of the inscribed linearized cone in contact axes.
RowMatrix cone_rows(double mu, int facets) {
  RowMatrix G(facets, 3);
  const double mu_in = mu * std::cos(M_PI / facets);
  const double norm = std::sqrt(1.0 + mu_in * mu_in);
  for (int i = 0; i < facets; ++i) {
    const double theta = 2.0 * M_PI * i / facets;
    G(i, 0) = std::cos(theta) / norm;
    G(i, 1) = std::sin(theta) / norm;
    G(i, 2) = mu_in / norm;
  }
  return G;
}

struct ContactCommon {
  Placement cone, zero, no_motion, cap;
  bool ramped = false;
  int facets = 4, block = 0, in_active = 0, in_mu = 0, in_margin = 0;
  double kd = 0.0, kp = 0.0, max_normal = kInf;
  int in_anchor = -1;  // the anchor's inputs (position feedback, kp > 0)
  Mat3 R_FC = Mat3::Identity();
  int points = 1;  // corners carrying the force block's 3-vectors

  // The force rows of one tick: cones (linearized), zero bounds, the cap.
  void force_rows(Kernel& k, const Mat3& R_WC) {
    const double activity = k.in()[in_active];
    const bool active = activity > 0.0;
    const double mu = k.in()[in_mu];
    const double margin = k.in()[in_margin] * std::min(activity, 1.0);
    const int z0 = k.forces[block].first, size = k.forces[block].second;
    auto A = k.Amat();
    const RowMatrix G = cone_rows(mu, facets) * R_WC.transpose();  // facets × 3, world axes
    auto rows = A.middleRows(cone.row, cone.count);
    rows.setZero();
    for (int c = 0; c < points; ++c) {
      rows.block(c * facets, z0 + 3 * c, facets, 3) = G;
    }
    for (int i = 0; i < cone.count; ++i) {
      k.lower.data[cone.row + i] = -kInf;
      k.upper.data[cone.row + i] = active ? -margin : kInf;
    }
    Eigen::VectorXd zlo(size), zup(size);
    zlo.setConstant(active ? -kInf : 0.0);
    zup.setConstant(active ? kInf : 0.0);
    k.var_bounds(zero.bounds, zlo, zup);
    if (ramped) {
      auto row = A.row(cap.row);
      row.setZero();
      const Vec3 down = -R_WC.col(2);
      for (int c = 0; c < points; ++c) row.segment(z0 + 3 * c, 3) = down.transpose();
      k.lower.data[cap.row] = -kInf;
      k.upper.data[cap.row] = activity >= 1.0 ? kInf : activity * max_normal;
    }
  }
};

struct PointContact : Term, ContactCommon {
  int in_R = 0, in_J = 0, in_jd = 0, in_w = 0, in_v = 0, in_p = -1;
  Vec3 p_FC = Vec3::Zero();
  void kinematics(Kernel& k) override {
    k.jacobians[block] = MapCM(k.in() + in_J, 3, k.nv);
  }
  void run(Kernel& k) override {
    const Mat3 R_WC = mat3(k.in() + in_R) * R_FC;
    force_rows(k, R_WC);
    const bool active = k.in()[in_active] > 0.0;
    auto rows = k.Amat().middleRows(no_motion.row, 3);
    rows.setZero();
    const MapCM J(k.in() + in_J, 3, k.nv);
    Eigen::VectorXd shift = Eigen::VectorXd::Zero(3);
    k.map_dv(J, rows, &shift);
    Eigen::VectorXd lo(3), up(3);
    if (active) {
      const Vec3 w = vec3(k.in() + in_w), v = vec3(k.in() + in_v), jd = vec3(k.in() + in_jd);
      Vec3 target = w.cross(v) - jd - kd * v;
      if (kp != 0.0) {
        // The frame's acceleration toward its anchor [p_WF; R_WF row-major], at C.
        const double* anchor = k.in() + in_anchor;
        const Mat3 R_WF = mat3(k.in() + in_R);
        const Vec3 p_WC = vec3(k.in() + in_p);
        const Vec3 p_WF = p_WC - R_WF * p_FC;
        const Vec3 theta = rotation_vector(mat3(anchor + 3) * R_WF.transpose());
        target += kp * (theta.cross(p_WC - p_WF) + vec3(anchor) - p_WF);
      }
      lo = target - shift;
      up = lo;
    } else {
      lo.setConstant(-kInf);
      up.setConstant(kInf);
    }
    k.bound_rows(no_motion, lo, up);
  }
};

struct PlanarContact : Term, ContactCommon {
  int in_R = 0, in_p = 0, in_w = 0, in_v = 0, in_J = 0, in_jd = 0;
  Vec3 p_FC = Vec3::Zero();
  RowMatrix corners_C;  // 4 × 3, relative to Co in C
  // This tick's contact-frame kinematics.
  RowMatrix J_C;  // 6 × nv spatial Jacobian at Co
  Vec3 w_C, v_C, ab_w, ab_v, p_C;
  Mat3 R_WC;
  void kinematics(Kernel& k) override {
    const Mat3 R_WF = mat3(k.in() + in_R);
    const Vec3 w = vec3(k.in() + in_w);
    const Vec3 p_FoCo_W = R_WF * p_FC;
    const MapCM J(k.in() + in_J, 6, k.nv);
    J_C = J;
    Mat3 skew;
    skew << 0, -p_FoCo_W.z(), p_FoCo_W.y(), p_FoCo_W.z(), 0, -p_FoCo_W.x(), -p_FoCo_W.y(),
        p_FoCo_W.x(), 0;
    J_C.bottomRows(3) -= skew * J.topRows(3);
    const double* jd = k.in() + in_jd;
    ab_w = Vec3(jd[0], jd[1], jd[2]);
    ab_v = Vec3(jd[3], jd[4], jd[5]) + ab_w.cross(p_FoCo_W) + w.cross(w.cross(p_FoCo_W));
    R_WC = R_WF * R_FC;
    p_C = vec3(k.in() + in_p) + p_FoCo_W;
    w_C = w;
    v_C = vec3(k.in() + in_v) + w.cross(p_FoCo_W);
    // Gᵀ J_C: the stacked corner Jacobians J_v − [r_i]× J_ω.
    RowMatrix& Jc = k.jacobians[block];
    Jc.resize(12, k.nv);
    for (int c = 0; c < 4; ++c) {
      const Vec3 r = R_WC * corners_C.row(c).transpose();
      Mat3 rx;
      rx << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
      Jc.middleRows(3 * c, 3) = J_C.bottomRows(3) - rx * J_C.topRows(3);
    }
  }
  void run(Kernel& k) override {
    force_rows(k, R_WC);
    const bool active = k.in()[in_active] > 0.0;
    auto rows = k.Amat().middleRows(no_motion.row, 6);
    rows.setZero();
    Eigen::VectorXd shift = Eigen::VectorXd::Zero(6);
    k.map_dv(J_C, rows, &shift);
    Eigen::VectorXd lo(6), up(6);
    if (active) {
      Eigen::VectorXd target(6);
      target.head<3>() = -ab_w;
      target.tail<3>() = w_C.cross(v_C) - ab_v;
      if (kd != 0.0) {
        target.head<3>() -= kd * w_C;
        target.tail<3>() -= kd * v_C;
      }
      if (kp != 0.0) {
        // Toward the anchor [p_WCo; R_WC row-major]: kp [log(R_anchor R_WCᵀ); p_anchor − p].
        const double* anchor = k.in() + in_anchor;
        target.head<3>() += kp * rotation_vector(mat3(anchor + 3) * R_WC.transpose());
        target.tail<3>() += kp * (vec3(anchor) - p_C);
      }
      lo = target - shift;
      up = lo;
    } else {
      lo.setConstant(-kInf);
      up.setConstant(kInf);
    }
    k.bound_rows(no_motion, lo, up);
  }
};

// ----- acceleration tasks: ‖J ν̇ + J̇ν − (a_ref + kp ε + kd ε̇)‖², weighted ---------------------
struct AccelTask : Term {
  int row = 0, rows_count = 0, index = 0;  // rows in TA, the task's index
  int in_kp = 0, in_kd = 0, in_w = 0, in_active = 0;
  // Filled by the family: this tick's J (m × nv), drift, ε, ε̇, a_ref.
  RowMatrix J;
  Eigen::VectorXd drift, e, edot, acc;
  virtual void task_kinematics(Kernel& k) = 0;
  void run(Kernel& k) override {
    const int mrows = rows_count;
    const double activity = k.in()[in_active];
    auto TA = k.TAmat().middleRows(row, mrows);
    double* b = k.tb.data + row;
    const double* w = k.in() + in_w;
    bool counts = activity > 0.0;
    bool any = false;
    for (int i = 0; i < mrows; ++i) any = any || w[i] * activity > 0.0;
    counts = counts && any;
    k.tactive.data[index] = counts ? 1.0 : 0.0;
    TA.setZero();
    if (!counts) {
      for (int i = 0; i < mrows; ++i) b[i] = 0.0;
      return;
    }
    task_kinematics(k);
    const double* kp = k.in() + in_kp;
    const double* kd = k.in() + in_kd;
    Eigen::VectorXd shift = Eigen::VectorXd::Zero(mrows);
    k.map_dv(J, TA, &shift);
    for (int i = 0; i < mrows; ++i) {
      const double kdi = std::isnan(kd[i]) ? 2.0 * std::sqrt(kp[i]) : kd[i];
      const double target = acc[i] + kp[i] * e[i] + kdi * edot[i] - drift[i];
      const double wi = w[i] * activity;
      const double sw = std::sqrt(wi);
      b[i] = (target - shift[i]) * sw;
      TA.row(i) *= sw;
    }
  }
};

Mat3 quaternion_matrix(const double* wxyz) {
  Eigen::Quaterniond q(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
  q.normalize();
  return Mat3(q.toRotationMatrix());
}

// CoM and Cartesian: p, v, J (3 × nv), J̇ν; reference [p; v; a] (9).
struct PointTask : AccelTask {
  int in_p = 0, in_v = 0, in_J = 0, in_jd = 0, in_ref = 0;
  IntVec axes;
  void task_kinematics(Kernel& k) override {
    const double* in = k.in();
    const MapCM Jall(in + in_J, 3, k.nv);
    const int mrows = rows_count;
    J.resize(mrows, k.nv);
    drift.resize(mrows), e.resize(mrows), edot.resize(mrows), acc.resize(mrows);
    for (int i = 0; i < mrows; ++i) {
      const int a = axes[i];
      J.row(i) = Jall.row(a);
      drift[i] = in[in_jd + a];
      e[i] = in[in_ref + a] - in[in_p + a];
      edot[i] = in[in_ref + 3 + a] - in[in_v + a];
      acc[i] = in[in_ref + 6 + a];
    }
  }
};

// Orientation: R_WF, ω, J_ω (3 × nv), J̇_ω ν; reference [quaternion (4); ω (3); ω̇ (3)].
struct RotationTask : AccelTask {
  int in_R = 0, in_w = 0, in_J = 0, in_jd = 0, in_ref = 0;
  IntVec axes;
  Mat3 R_FB = Mat3::Identity();
  void task_kinematics(Kernel& k) override {
    const double* in = k.in();
    const MapCM Jw(in + in_J, 3, k.nv);
    const Mat3 R_WB = mat3(in + in_R) * R_FB;
    const Vec3 err = rotation_vector(quaternion_matrix(in + in_ref) * R_WB.transpose());
    const int mrows = rows_count;
    J.resize(mrows, k.nv);
    drift.resize(mrows), e.resize(mrows), edot.resize(mrows), acc.resize(mrows);
    for (int i = 0; i < mrows; ++i) {
      const int a = axes[i];
      J.row(i) = Jw.row(a);
      drift[i] = in[in_jd + a];
      e[i] = err[a];
      edot[i] = in[in_ref + 4 + a] - in[in_w + a];
      acc[i] = in[in_ref + 7 + a];
    }
  }
};

// Pose: the point's position on some axes, then the frame's three rotation axes;
// reference [p (3); quaternion (4); v (3); ω (3); a (3); ω̇ (3)].
struct PoseTask : AccelTask {
  int in_p = 0, in_v = 0, in_Jp = 0, in_jdp = 0, in_R = 0, in_w = 0, in_Jw = 0, in_jdw = 0,
      in_ref = 0;
  IntVec axes;
  Mat3 R_FB = Mat3::Identity();
  void task_kinematics(Kernel& k) override {
    const double* in = k.in();
    const int np = static_cast<int>(axes.size());
    const int mrows = rows_count;
    J.resize(mrows, k.nv);
    drift.resize(mrows), e.resize(mrows), edot.resize(mrows), acc.resize(mrows);
    const MapCM Jp(in + in_Jp, 3, k.nv), Jw(in + in_Jw, 3, k.nv);
    for (int i = 0; i < np; ++i) {
      const int a = axes[i];
      J.row(i) = Jp.row(a);
      drift[i] = in[in_jdp + a];
      e[i] = in[in_ref + a] - in[in_p + a];
      edot[i] = in[in_ref + 7 + a] - in[in_v + a];
      acc[i] = in[in_ref + 13 + a];
    }
    const Mat3 R_WB = mat3(in + in_R) * R_FB;
    const Vec3 err = rotation_vector(quaternion_matrix(in + in_ref + 3) * R_WB.transpose());
    for (int a = 0; a < 3; ++a) {
      const int i = np + a;
      J.row(i) = Jw.row(a);
      drift[i] = in[in_jdw + a];
      e[i] = err[a];
      edot[i] = in[in_ref + 10 + a] - in[in_w + a];
      acc[i] = in[in_ref + 16 + a];
    }
  }
};

// Full and partial posture: q, v of the joints (packed), rows selecting their ν̇.
struct JointsTask : AccelTask {
  int in_q = 0, in_v = 0, in_ref = 0;
  IntVec vidx;
  void task_kinematics(Kernel& k) override {
    const double* in = k.in();
    const int mrows = rows_count;
    J = RowMatrix::Zero(mrows, k.nv);
    drift = Eigen::VectorXd::Zero(mrows);
    e.resize(mrows), edot.resize(mrows), acc.resize(mrows);
    for (int i = 0; i < mrows; ++i) {
      J(i, vidx[i]) = 1.0;
      e[i] = in[in_ref + i] - in[in_q + i];
      edot[i] = in[in_ref + mrows + i] - in[in_v + i];
      acc[i] = in[in_ref + 2 * mrows + i];
    }
  }
};

// ----- the regularization ------------------------------------------------------------------------
void Kernel::regularize() {
  MapM Hm(H.data, nz, nz);
  MapV gv(g.data, nz);
  Hm.setZero();
  Hm.diagonal() = reg_diag;
  gv.setZero();
  if (elim_reg > 0.0 && ne > 0) {
    Hm.noalias() += elim_reg * (Smat().transpose() * Smat());
    gv.noalias() += elim_reg * (Smat().transpose() * svec());
  }
  if (!internal) return;
  const int nf = f1 - f0;
  for (int i = 0; i < nf; ++i) Hm(f0 + i, f0 + i) += force_weight;
  if (fb_rows.empty()) return;
  // The active force blocks (not held at zero by this tick's bounds).
  std::vector<int> active;
  for (size_t b = 0; b < forces.size(); ++b) {
    bool zero = true;
    for (int i = 0; i < forces[b].second && zero; ++i) {
      const int z = forces[b].first + i;
      zero = var_lower.data[z] == 0.0 && var_upper.data[z] == 0.0;
    }
    if (!zero) active.push_back(static_cast<int>(b));
  }
  if (active.empty()) return;
  int cols = 0;
  for (int b : active) cols += forces[b].second;
  const int r = static_cast<int>(fb_rows.size());
  Eigen::MatrixXd C(r, cols);
  int c0 = 0;
  for (int b : active) {
    const int size = forces[b].second;
    for (int i = 0; i < r; ++i) C.block(i, c0, 1, size) = -jacobians[b].col(fb_rows[i]).transpose();
    c0 += size;
  }
  // C⁺C = Wᵀ W with the rows of W an orthonormal basis of C's row space.
  const Eigen::MatrixXd gram = C * C.transpose();
  const double scale = std::max(gram.diagonal().maxCoeff(), 1e-300);
  Eigen::MatrixXd W;
  llt.compute(gram);
  bool use_cholesky = llt.info() == Eigen::Success;
  if (use_cholesky) {
    const Eigen::MatrixXd L = llt.matrixL();
    const double dmin = L.diagonal().minCoeff();
    use_cholesky = dmin * dmin > 1e-10 * scale;
    if (use_cholesky) W = L.triangularView<Eigen::Lower>().solve(C);
  }
  if (!use_cholesky) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
    const Eigen::VectorXd& values = eig.eigenvalues();
    const double top = std::max(values[values.size() - 1], 1e-300);
    std::vector<int> keep;
    for (int i = 0; i < values.size(); ++i) {
      if (values[i] > 1e-12 * top) keep.push_back(i);
    }
    W.resize(keep.size(), cols);
    for (size_t i = 0; i < keep.size(); ++i) {
      W.row(i) = (eig.eigenvectors().col(keep[i]).transpose() * C) / std::sqrt(values[keep[i]]);
    }
  }
  const Eigen::MatrixXd P = W.transpose() * W;
  // Subtract w P on the active blocks' rows and columns.
  std::vector<int> index;
  for (int b : active) {
    for (int i = 0; i < forces[b].second; ++i) index.push_back(forces[b].first + i);
  }
  for (int i = 0; i < cols; ++i) {
    for (int j = 0; j < cols; ++j) Hm(index[i], index[j]) -= force_weight * P(i, j);
  }
}

int Kernel::run() {
  // Variable bounds start free each tick; each bound constraint intersects.
  for (int i = 0; i < nz; ++i) {
    var_lower.data[i] = -kInf;
    var_upper.data[i] = kInf;
  }
  for (auto& term : terms) term->kinematics(*this);
  for (auto& term : terms) term->run(*this);  // the equation of motion is first
  regularize();
  // Non-finite numbers anywhere: the Python side looks for the culprit.
  auto finite = [](const double* p, int count, bool nan_only) {
    for (int i = 0; i < count; ++i) {
      if (nan_only ? std::isnan(p[i]) : !std::isfinite(p[i])) return false;
    }
    return true;
  };
  if (!finite(H.data, nz * nz, false) || !finite(g.data, nz, false) ||
      !finite(A.data, m * nz, false) || !finite(lower.data, m, true) ||
      !finite(upper.data, m, true) || !finite(TA.data, mt * nz, false) ||
      !finite(tb.data, mt, false)) {
    return 1;
  }
  return 0;
}

// ----- construction from the Python plan ---------------------------------------------------------
std::unique_ptr<Term> make_term(Kernel& k, const py::dict& d) {
  const std::string kind = d["kind"].cast<std::string>();
  auto accel = [&](AccelTask& t) {
    t.row = integer(d, "row");
    t.rows_count = integer(d, "rows");
    t.index = integer(d, "index");
    t.in_kp = integer(d, "kp");
    t.in_kd = integer(d, "kd");
    t.in_w = integer(d, "weight");
    t.in_active = integer(d, "active");
  };
  auto contact = [&](ContactCommon& c) {
    c.cone = Placement::from(d["cone"].cast<py::dict>());
    c.zero = Placement::from(d["zero"].cast<py::dict>());
    c.no_motion = Placement::from(d["no_motion"].cast<py::dict>());
    c.ramped = d["ramped"].cast<bool>();
    if (c.ramped) c.cap = Placement::from(d["cap"].cast<py::dict>());
    c.facets = integer(d, "facets");
    c.block = integer(d, "block");
    c.in_active = integer(d, "active");
    c.in_mu = integer(d, "mu");
    c.in_margin = integer(d, "margin");
    c.kd = real(d, "kd");
    c.kp = real(d, "kp");
    if (c.kp != 0.0) c.in_anchor = integer(d, "anchor");
    c.max_normal = real(d, "max_normal");
    c.R_FC = Eigen::Map<const Mat3>(reals(d, "R_FC").data());
  };
  if (kind == "dynamics") {
    auto t = std::make_unique<Dynamics>();
    if (d.contains("rows")) t->rows = Placement::from(d["rows"].cast<py::dict>());
    t->kept = ints(d, "kept");
    return t;
  }
  if (kind == "fixed") {
    auto t = std::make_unique<Fixed>();
    t->where = Placement::from(d["where"].cast<py::dict>());
    t->block = integer(d, "block");
    const auto A = d["A"].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    t->Ab = MapCM(A.data(), A.shape(0), A.shape(1));
    const auto lo = reals(d, "lower"), up = reals(d, "upper");
    t->lo = Eigen::Map<const Eigen::VectorXd>(lo.data(), lo.size());
    t->up = Eigen::Map<const Eigen::VectorXd>(up.data(), up.size());
    return t;
  }
  auto limits = [&](JointLimitsCommon& t) {
    t.where = Placement::from(d["where"].cast<py::dict>());
    t.vidx = ints(d, "vidx");
    t.joints = ints(d, "joints");
    t.in_q = integer(d, "q");
    t.in_v = integer(d, "v");
    t.in_flight = integer(d, "flight");
    t.flight_rows = integer(d, "flight_rows");
    t.dt = real(d, "dt");
    t.braking = braking_of(d);
  };
  auto vector = [&](const char* key) {
    const auto values = reals(d, key);
    return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(values.data(), values.size()));
  };
  if (kind == "joint_position_limits") {
    auto t = std::make_unique<JointPositionLimits>();
    limits(*t);
    t->q_upper = vector("q_upper");
    t->q_lower = vector("q_lower");
    t->v_lower = vector("v_lower");
    t->v_upper = vector("v_upper");
    t->integration = integer(d, "integration");
    t->viability = d["viability"].cast<bool>();
    t->horizon = real(d, "horizon");
    return t;
  }
  if (kind == "joint_velocity_limits") {
    auto t = std::make_unique<JointVelocityLimits>();
    limits(*t);
    t->v_lower = vector("v_lower");
    t->v_upper = vector("v_upper");
    return t;
  }
  if (kind == "point_contact") {
    auto t = std::make_unique<PointContact>();
    contact(*t);
    t->in_R = integer(d, "R");
    t->in_J = integer(d, "J");
    t->in_jd = integer(d, "jd");
    t->in_w = integer(d, "w");
    t->in_v = integer(d, "v");
    if (t->kp != 0.0) {
      t->in_p = integer(d, "p");
      t->p_FC = Eigen::Map<const Vec3>(reals(d, "p_FC").data());
    }
    t->points = 1;
    return t;
  }
  if (kind == "planar_contact") {
    auto t = std::make_unique<PlanarContact>();
    contact(*t);
    t->in_R = integer(d, "R");
    t->in_p = integer(d, "p");
    t->in_w = integer(d, "w");
    t->in_v = integer(d, "v");
    t->in_J = integer(d, "J");
    t->in_jd = integer(d, "jd");
    t->points = 4;
    t->p_FC = Eigen::Map<const Vec3>(reals(d, "p_FC").data());
    const auto corners = reals(d, "corners_C");
    t->corners_C = MapCM(corners.data(), 4, 3);
    return t;
  }
  if (kind == "point_task") {
    auto t = std::make_unique<PointTask>();
    accel(*t);
    t->in_p = integer(d, "p");
    t->in_v = integer(d, "v");
    t->in_J = integer(d, "J");
    t->in_jd = integer(d, "jd");
    t->in_ref = integer(d, "ref");
    t->axes = ints(d, "axes");
    return t;
  }
  if (kind == "rotation_task") {
    auto t = std::make_unique<RotationTask>();
    accel(*t);
    t->in_R = integer(d, "R");
    t->in_w = integer(d, "w");
    t->in_J = integer(d, "J");
    t->in_jd = integer(d, "jd");
    t->in_ref = integer(d, "ref");
    t->axes = ints(d, "axes");
    t->R_FB = Eigen::Map<const Mat3>(reals(d, "R_FB").data());
    return t;
  }
  if (kind == "pose_task") {
    auto t = std::make_unique<PoseTask>();
    accel(*t);
    t->in_p = integer(d, "p");
    t->in_v = integer(d, "v");
    t->in_Jp = integer(d, "Jp");
    t->in_jdp = integer(d, "jdp");
    t->in_R = integer(d, "R");
    t->in_w = integer(d, "w");
    t->in_Jw = integer(d, "Jw");
    t->in_jdw = integer(d, "jdw");
    t->in_ref = integer(d, "ref");
    t->axes = ints(d, "axes");
    t->R_FB = Eigen::Map<const Mat3>(reals(d, "R_FB").data());
    return t;
  }
  if (kind == "joints_task") {
    auto t = std::make_unique<JointsTask>();
    accel(*t);
    t->in_q = integer(d, "q");
    t->in_v = integer(d, "v");
    t->in_ref = integer(d, "ref");
    t->vidx = ints(d, "vidx");
    return t;
  }
  throw std::invalid_argument("unknown kernel term kind '" + kind + "'");
}

std::unique_ptr<Kernel> make_kernel(const py::dict& spec) {
  auto k = std::make_unique<Kernel>();
  k->nv = integer(spec, "nv");
  k->na = integer(spec, "na");
  k->nz = integer(spec, "nz");
  k->form = integer(spec, "formulation");
  k->dv0 = integer(spec, "dv0");
  k->tau0 = integer(spec, "tau0");
  k->actuated = ints(spec, "actuated");
  k->unactuated = ints(spec, "unactuated");
  k->fb_rows = ints(spec, "fb_rows");
  for (auto item : spec["forces"]) {
    auto pair = item.cast<std::pair<int, int>>();
    k->forces.push_back(pair);
  }
  k->jacobians.assign(k->forces.size(), RowMatrix());
  const auto B = spec["B"].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
  k->B = MapCM(B.data(), B.shape(0), B.shape(1));
  k->input = Buffer(spec["input"]);
  k->oM = integer(spec, "M");
  k->on = integer(spec, "n");
  k->H = Buffer(spec["H"]);
  k->g = Buffer(spec["g"]);
  k->A = Buffer(spec["A"]);
  k->lower = Buffer(spec["lower"]);
  k->upper = Buffer(spec["upper"]);
  k->var_lower = Buffer(spec["var_lower"]);
  k->var_upper = Buffer(spec["var_upper"]);
  k->TA = Buffer(spec["TA"]);
  k->tb = Buffer(spec["tb"]);
  k->tactive = Buffer(spec["tactive"]);
  k->S = Buffer(spec["S"]);
  k->s = Buffer(spec["s"]);
  k->m = static_cast<int>(k->lower.array.size());
  k->mt = static_cast<int>(k->tb.array.size());
  k->ne = static_cast<int>(k->s.array.size());
  const auto reg = reals(spec, "reg_diag");
  k->reg_diag = Eigen::Map<const Eigen::VectorXd>(reg.data(), reg.size());
  k->elim_reg = real(spec, "elim_reg");
  k->internal = spec["internal"].cast<bool>();
  k->force_weight = real(spec, "force_weight");
  k->f0 = integer(spec, "f0");
  k->f1 = integer(spec, "f1");
  for (auto item : spec["terms"]) k->terms.push_back(make_term(*k, item.cast<py::dict>()));
  return k;
}

}  // namespace

PYBIND11_MODULE(_kernel, module) {
  module.doc() = "The controller's compiled QP assembly (see ocra_drake.controllers.kernel).";
  py::class_<Kernel>(module, "Kernel")
      .def(py::init(&make_kernel), py::arg("spec"))
      .def("run", &Kernel::run,
           "Writes this tick's rows, bounds, elimination and regularization; returns 0, or "
           "1 when a number is not finite.");
}
