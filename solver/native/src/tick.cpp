// taskspec's compiled tick: the controller side of a tick in native code, against Pinocchio's headers.
//
// This file holds the kinematics stage (paper II, eqs. 3-6): one call computes the joint Jacobians,
// the world pose and LOCAL_WORLD_ALIGNED Jacobian of every robot-attached feature frame, and the
// rows z, J_Z of every constraint whose chart has a compiled twin (pose, distance, cylindrical,
// spherical). It writes into numpy buffers that the Python Kinematics owns, so the rest of the
// tick reads the same arrays on either path. A second call (NativeHierarchy::tick) does the
// first-order laws, the bounds and the posture rate (NativeLaws) and the closed form of the
// priority levels; ServoLaw is the MuJoCo plant's servo substep. Python stays the reference implementation (solver/control/kinematics.py and
// solver/compile/charts/): the formulas here are the same, and tests compare the two paths.
//
// The Pinocchio model is rebuilt here from the Python model's joints and frames (kind, parent,
// placement, axis): only Pinocchio's headers are used, so the extension does not depend on the
// binary layout of the `pin` wheel's Python objects or libraries.

#include <cmath>
#include <limits>
#include <memory>
#include <utility>
#include <stdexcept>
#include <string>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "qp_level.hpp"
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

using taskspec::QPOutcome;
using taskspec::solve_qp;

namespace py = pybind11;
namespace pin = pinocchio;

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using Mat3X = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using RowMat3X = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

constexpr double SINGULAR_EPS = 1e-9;        // solver/compile/charts/base.py
constexpr double EULER_SINGULAR_COS = 1e-3;  // solver/compile/poses.py

enum Chart { POSE = 0, DISTANCE = 1, CYLINDRICAL = 2, SPHERICAL = 3 };

// The 4 x 4 homogeneous matrix of a numpy array, as an SE3.
pin::SE3 se3_of(const Array& M) {
    if (M.ndim() != 2 || M.shape(0) != 4 || M.shape(1) != 4) throw std::invalid_argument("placement must be 4 x 4");
    auto m = M.unchecked<2>();
    Mat3 R;
    Vec3 p;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) R(i, j) = m(i, j);
        p(i) = m(i, 3);
    }
    return pin::SE3(R, p);
}

Vec3 vec3_of(const Array& a, const char* what) {
    if (a.ndim() != 1 || a.shape(0) != 3) throw std::invalid_argument(std::string(what) + " must have 3 entries");
    auto v = a.unchecked<1>();
    return Vec3(v(0), v(1), v(2));
}

Mat3 mat3_of(const Array& a, const char* what) {
    if (a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) throw std::invalid_argument(std::string(what) + " must be 3 x 3");
    auto m = a.unchecked<2>();
    Mat3 R;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R(i, j) = m(i, j);
    return R;
}

pin::JointModel joint_of(const std::string& kind, const Vec3& axis) {
    if (kind == "JointModelRX") return pin::JointModelRX();
    if (kind == "JointModelRY") return pin::JointModelRY();
    if (kind == "JointModelRZ") return pin::JointModelRZ();
    if (kind == "JointModelRevoluteUnaligned") return pin::JointModelRevoluteUnaligned(axis);
    if (kind == "JointModelRUBX") return pin::JointModelRUBX();
    if (kind == "JointModelRUBY") return pin::JointModelRUBY();
    if (kind == "JointModelRUBZ") return pin::JointModelRUBZ();
    if (kind == "JointModelRevoluteUnboundedUnaligned") return pin::JointModelRevoluteUnboundedUnaligned(axis);
    if (kind == "JointModelPX") return pin::JointModelPX();
    if (kind == "JointModelPY") return pin::JointModelPY();
    if (kind == "JointModelPZ") return pin::JointModelPZ();
    if (kind == "JointModelPrismaticUnaligned") return pin::JointModelPrismaticUnaligned(axis);
    if (kind == "JointModelFreeFlyer") return pin::JointModelFreeFlyer();
    if (kind == "JointModelPlanar") return pin::JointModelPlanar();
    if (kind == "JointModelSpherical") return pin::JointModelSpherical();
    if (kind == "JointModelSphericalZYX") return pin::JointModelSphericalZYX();
    if (kind == "JointModelTranslation") return pin::JointModelTranslation();
    throw std::invalid_argument("joint kind " + kind + " has no compiled twin");
}

// One chart on one feature pair: the rows it fills (solver/compile/charts, PairPlan).
struct Plan {
    int chart;
    int f1, f2;
    std::vector<int> coords;  // indices into the chart's coordinates
    std::vector<int> rows;    // the flat rows they fill
};

}  // namespace

// The kinematics stage of one compiled task (see the file's comment).
class NativeKinematics {
  public:
    const pin::Model& model() const { return model_; }

    // joints: (kind, parent, placement 4x4, axis 3, mass, centre of mass 3, rotational inertia 3x3 about
    // it) for joints 1..; features, in feature order: (kind, joint, placement 4x4) with kind 0 a
    // world-fixed feature (placement: its world pose), 1 a frame on joint `joint`, 2 the centre of
    // mass of the subtree of `joint` (placement: the offset, world axes).
    NativeKinematics(const std::vector<py::tuple>& joints, const std::vector<py::tuple>& features, int nq, int nv) {
        for (const auto& j : joints) {
            std::string kind = j[0].cast<std::string>();
            int parent = j[1].cast<int>();
            pin::SE3 M = se3_of(j[2].cast<Array>());
            Vec3 axis = vec3_of(j[3].cast<Array>(), "axis");
            std::string name = "j" + std::to_string(model_.njoints);
            pin::JointIndex id = model_.addJoint(static_cast<pin::JointIndex>(parent), joint_of(kind, axis), M, name);
            model_.appendBodyToJoint(id, pin::Inertia(j[4].cast<double>(), vec3_of(j[5].cast<Array>(), "lever"),
                                                      mat3_of(j[6].cast<Array>(), "inertia")));
        }
        if (model_.nq != nq || model_.nv != nv)
            throw std::invalid_argument("the rebuilt model has nq, nv = " + std::to_string(model_.nq) + ", " +
                                        std::to_string(model_.nv) + ", not " + std::to_string(nq) + ", " + std::to_string(nv));
        nf_ = static_cast<int>(features.size());
        frame_.assign(nf_, -1);
        R_.assign(nf_, Mat3::Identity());
        p_.assign(nf_, Vec3::Zero());
        com_root_.assign(nf_, -1);
        for (int i = 0; i < nf_; ++i) {
            int kind = features[i][0].cast<int>();
            int joint = features[i][1].cast<int>();
            pin::SE3 M = se3_of(features[i][2].cast<Array>());
            R_[i] = M.rotation();
            p_[i] = M.translation();
            if (kind == 0) continue;
            if (joint < 0 || joint >= model_.njoints) throw std::invalid_argument("feature joint out of range");
            if (kind == 2) {
                com_root_[i] = joint;
                p_off_.push_back(M.translation());
            } else {
                pin::Frame f("f" + std::to_string(i), static_cast<pin::JointIndex>(joint), M, pin::OP_FRAME);
                frame_[i] = static_cast<int>(model_.addFrame(f));
            }
            robot_.push_back(i);
        }
        data_ = pin::Data(model_);
        nv_ = nv;
        nq_ = nq;
        J6_ = pin::Data::Matrix6x::Zero(6, nv);
        Jv_.assign(nf_, Mat3X::Zero(3, nv));
        Jw_.assign(nf_, Mat3X::Zero(3, nv));
    }

    int n_robot() const { return static_cast<int>(robot_.size()); }

    // The numpy buffers this stage writes: z (n_rows), J (n_rows, nv), and per robot feature (in the
    // order of robot_features()) R (n, 3, 3), p (n, 3), Jv and Jw (n, 3, nv). Kept alive here.
    void bind(py::array_t<double> z, py::array_t<double> J, py::array_t<double> R, py::array_t<double> p,
              py::array_t<double> Jv, py::array_t<double> Jw) {
        auto need = [](const py::array_t<double>& a, std::vector<py::ssize_t> shape, const char* what) {
            if (!(a.flags() & py::array::c_style) || a.ndim() != static_cast<py::ssize_t>(shape.size()))
                throw std::invalid_argument(std::string(what) + ": a C-contiguous float64 array is needed");
            for (size_t k = 0; k < shape.size(); ++k)
                if (a.shape(k) != shape[k]) throw std::invalid_argument(std::string(what) + ": wrong shape");
        };
        py::ssize_t n = n_robot();
        need(z, {z.shape(0)}, "z");
        need(J, {z.shape(0), nv_}, "J");
        need(R, {n, 3, 3}, "R");
        need(p, {n, 3}, "p");
        need(Jv, {n, 3, nv_}, "Jv");
        need(Jw, {n, 3, nv_}, "Jw");
        n_rows_ = static_cast<int>(z.shape(0));
        z_ = z; J_ = J; Rb_ = R; pb_ = p; Jvb_ = Jv; Jwb_ = Jw;
        bound_ = true;
    }

    std::vector<int> robot_features() const { return robot_; }

    int add_plan(int chart, int f1, int f2, std::vector<int> coords, std::vector<int> rows) {
        if (chart < POSE || chart > SPHERICAL) throw std::invalid_argument("unknown chart id");
        if (f1 < 0 || f1 >= nf_ || f2 < 0 || f2 >= nf_) throw std::invalid_argument("feature index out of range");
        if (coords.size() != rows.size()) throw std::invalid_argument("coords and rows differ in length");
        int ncoord = 3;
        if (chart == POSE) ncoord = 6;
        for (size_t k = 0; k < coords.size(); ++k) {
            if (coords[k] < 0 || coords[k] >= ncoord) throw std::invalid_argument("coordinate index out of range");
            if (rows[k] < 0 || (bound_ && rows[k] >= n_rows_)) throw std::invalid_argument("row index out of range");
        }
        plans_.push_back(Plan{chart, f1, f2, std::move(coords), std::move(rows)});
        return static_cast<int>(plans_.size()) - 1;
    }

    // Which plans update(q, partial=True) evaluates.
    void set_partial(std::vector<int> ids) {
        for (int i : ids)
            if (i < 0 || i >= static_cast<int>(plans_.size())) throw std::invalid_argument("plan index out of range");
        partial_ = std::move(ids);
        has_partial_ = true;
    }

    // Place world-fixed feature i at (R, p) (an estimated object moved).
    void set_world(int i, const Array& R, const Array& p) {
        if (i < 0 || i >= nf_ || frame_[i] >= 0 || com_root_[i] >= 0) throw std::invalid_argument("not a world-fixed feature");
        R_[i] = mat3_of(R, "R");
        p_[i] = vec3_of(p, "p");
    }

    // Kinematics at q, then the rows of every plan (partial: those of set_partial). Returns True if a
    // row is at a singular point of its chart.
    bool update(const Array& q, bool partial) {
        if (!bound_) throw std::runtime_error("bind() the buffers first");
        if (q.ndim() != 1 || q.shape(0) != nq_)
            throw std::invalid_argument("q must have " + std::to_string(nq_) + " entries");
        Eigen::Map<const Eigen::VectorXd> qv(q.data(), nq_);
        pin::computeJointJacobians(model_, data_, qv);
        auto Rb = Rb_.mutable_unchecked<3>();
        auto pb = pb_.mutable_unchecked<2>();
        double* Jvb = Jvb_.mutable_data();
        double* Jwb = Jwb_.mutable_data();
        size_t n_com = 0;
        for (size_t k = 0; k < robot_.size(); ++k) {
            int i = robot_[k];
            if (com_root_[i] >= 0) {  // p = c(q) + p_off, R = R_off, J_v = J_com, J_w = 0
                Jv_[i].setZero();
                pin::jacobianSubtreeCenterOfMass(model_, data_, static_cast<pin::JointIndex>(com_root_[i]), Jv_[i]);
                p_[i] = data_.com[com_root_[i]] + p_off_[n_com++];
            } else {
                const pin::SE3& M = pin::updateFramePlacement(model_, data_, static_cast<pin::FrameIndex>(frame_[i]));
                R_[i] = M.rotation();
                p_[i] = M.translation();
                J6_.setZero();
                pin::getFrameJacobian(model_, data_, static_cast<pin::FrameIndex>(frame_[i]), pin::LOCAL_WORLD_ALIGNED, J6_);
                Jv_[i] = J6_.topRows<3>();
                Jw_[i] = J6_.bottomRows<3>();
            }
            for (int a = 0; a < 3; ++a) {
                pb(k, a) = p_[i](a);
                for (int b = 0; b < 3; ++b) Rb(k, a, b) = R_[i](a, b);
            }
            Eigen::Map<RowMat3X>(Jvb + k * 3 * nv_, 3, nv_) = Jv_[i];
            Eigen::Map<RowMat3X>(Jwb + k * 3 * nv_, 3, nv_) = Jw_[i];
        }
        double* z = z_.mutable_data();
        Eigen::Map<RowMat> J(J_.mutable_data(), n_rows_, nv_);
        bool singular = false;
        if (partial && has_partial_) {
            for (int id : partial_) singular |= evaluate(plans_[id], z, J);
        } else {
            for (const Plan& pl : plans_) singular |= evaluate(pl, z, J);
        }
        return singular;
    }

  private:
    // The position charts (solver/compile/charts/distance.py, cylindrical.py, spherical.py): their
    // coordinates of d = (dx, dy, dz), their rows D_p (z' = D_p d') and their singular points, where
    // a radius below SINGULAR_EPS is replaced by it (direction rows shrink to zero, angle rows are 0).
    static void position_local(int chart, const Vec3& d, double val[3], Mat3& Dp, bool sing[3]) {
        const double dx = d(0), dy = d(1), dz = d(2);
        const double rho = std::hypot(dx, dy);
        const bool sing_rho = !(rho > SINGULAR_EPS);
        const double rhos = sing_rho ? SINGULAR_EPS : rho;
        if (chart == DISTANCE) {  // point |d|, line hypot(dx, dy), plane dz
            const double r = std::hypot(rho, dz);
            const bool sing_r = !(r > SINGULAR_EPS);
            const double rs = sing_r ? SINGULAR_EPS : r;
            val[0] = r; val[1] = rho; val[2] = dz;
            Dp << dx / rs, dy / rs, dz / rs, dx / rhos, dy / rhos, 0.0, 0.0, 0.0, 1.0;
            sing[0] = sing_r; sing[1] = sing_rho;
        } else if (chart == CYLINDRICAL) {  // r, theta about f1's z, height z
            val[0] = rho; val[1] = std::atan2(dy, dx); val[2] = dz;
            Dp(0, 0) = dx / rhos; Dp(0, 1) = dy / rhos;
            if (!sing_rho) {
                const double k = 1.0 / (rho * rho);
                Dp(1, 0) = -dy * k; Dp(1, 1) = dx * k;
            }
            Dp(2, 2) = 1.0;
            sing[0] = sing[1] = sing_rho;
        } else {  // SPHERICAL: r, azimuth, elevation
            const double r = std::hypot(rho, dz);
            const bool sing_r = !(r > SINGULAR_EPS);
            const double rs = sing_r ? SINGULAR_EPS : r;
            Dp.row(0) << dx / rs, dy / rs, dz / rs;
            if (!sing_rho) {
                const double k = 1.0 / (rho * rho);
                Dp(1, 0) = -dy * k; Dp(1, 1) = dx * k;
                const double m = 1.0 / (r * r), c = -dz / rho * m;
                Dp.row(2) << dx * c, dy * c, rho * m;
            }
            val[0] = r; val[1] = std::atan2(dy, dx); val[2] = std::atan2(dz, rho);
            sing[0] = sing_r; sing[1] = sing[2] = sing_rho;
        }
    }

    bool evaluate(const Plan& pl, double* z, Eigen::Map<RowMat>& J) {
        const Mat3 R1t = R_[pl.f1].transpose();
        const Vec3 dw = p_[pl.f2] - p_[pl.f1];
        const Vec3 d = R1t * dw;
        // d' = R1^T V qdot, V = J_v2 - J_v1 + [p2 - p1]x J_w1 (world features: zero Jacobians)
        Mat3X V = Jv_[pl.f2] - Jv_[pl.f1];
        V.row(0) += dw(1) * Jw_[pl.f1].row(2) - dw(2) * Jw_[pl.f1].row(1);
        V.row(1) += dw(2) * Jw_[pl.f1].row(0) - dw(0) * Jw_[pl.f1].row(2);
        V.row(2) += dw(0) * Jw_[pl.f1].row(1) - dw(1) * Jw_[pl.f1].row(0);
        bool singular = false;
        if (pl.chart == POSE) {
            bool need_ang = false;
            for (int c : pl.coords) need_ang |= c >= 3;
            Mat3 Einv = Mat3::Zero();
            double ang[3] = {0.0, 0.0, 0.0};
            if (need_ang) {
                const Mat3 Rr = R1t * R_[pl.f2];
                const double alpha = std::atan2(Rr(1, 0), Rr(0, 0));
                const double beta = std::atan2(-Rr(2, 0), std::hypot(Rr(0, 0), Rr(1, 0)));
                const double gamma = std::atan2(Rr(2, 1), Rr(2, 2));
                const double ca = std::cos(alpha), sa = std::sin(alpha);
                double cb = std::cos(beta);
                if (std::abs(cb) < EULER_SINGULAR_COS) {
                    singular = true;
                    cb = std::copysign(EULER_SINGULAR_COS, cb != 0 ? cb : 1.0);
                }
                const double tb = std::sin(beta) / cb;
                Einv << ca * tb, sa * tb, 1.0, -sa, ca, 0.0, ca / cb, sa / cb, 0.0;
                ang[0] = alpha; ang[1] = beta; ang[2] = gamma;
            }
            const Mat3X W = Jw_[pl.f2] - Jw_[pl.f1];
            for (size_t k = 0; k < pl.coords.size(); ++k) {
                const int c = pl.coords[k], r = pl.rows[k];
                if (c < 3) {
                    z[r] = d(c);
                    J.row(r) = R1t.row(c) * V;
                } else {
                    z[r] = ang[c - 3];
                    J.row(r) = (Einv.row(c - 3) * R1t) * W;
                }
            }
        } else {  // a chart of f2's origin in f1 alone (D_w = 0): values, D_p and singular per coordinate
            double val[3];
            Mat3 Dp = Mat3::Zero();
            bool sing[3] = {false, false, false};
            position_local(pl.chart, d, val, Dp, sing);
            for (size_t k = 0; k < pl.coords.size(); ++k) {
                const int c = pl.coords[k], r = pl.rows[k];
                z[r] = val[c];
                J.row(r) = (Dp.row(c) * R1t) * V;
                singular |= sing[c];
            }
        }
        return singular;
    }

    pin::Model model_;
    pin::Data data_;
    int nq_ = 0, nv_ = 0, nf_ = 0, n_rows_ = 0;
    std::vector<int> frame_;  // per feature: the frame id in model_, -1 for world-fixed
    std::vector<int> robot_;  // the robot-attached features (frames and centres of mass)
    std::vector<int> com_root_;  // per feature: the root joint of its subtree's centre of mass, or -1
    std::vector<Vec3> p_off_;  // per centre-of-mass feature, in order: its offset [m, world axes]
    std::vector<Mat3> R_;
    std::vector<Vec3> p_;
    std::vector<Mat3X> Jv_, Jw_;
    pin::Data::Matrix6x J6_;
    std::vector<Plan> plans_;
    std::vector<int> partial_;
    bool has_partial_ = false, bound_ = false;
    py::array_t<double> z_, J_, Rb_, pb_, Jvb_, Jwb_;
};

// ------------------------------------------------------------------------------------------------
// The first-order laws of one plan and the joint-velocity bounds (velocity-resolved control), the
// arithmetic that follows the targets' evaluation (which stays in Python: profiles, blends, user
// profiles write z_d and the feedforward rates into the laws' arrays first):
//
//   sine targets           z_d = off + amp sin(w (t - t0) + phase), zdot_d = amp w cos(...) inside
//                          [t0, t1]; outside, the value at the nearer end and zdot_d = 0
//   geometric equalities   e = z_d - z (angles wrapped to (-pi, pi]),  rate = K_P e + zdot_d,
//                          err = err_z = -e                                      [m, rad; m/s, rad/s]
//   force equalities       F_d, z_d = F_d / (k s),  err = F_m - F_d,  err_z = err / (k s),
//                          rate = (Fdot_d + K_PF (F_d - F_m)) / (k s)             [N; m/s]
//   max_rate               rate clamped to [-m, m] per row
//   feedforward            rate -= zdot_u (the estimators' -J_u chi_hat', after every law)
//   bounds                 lb = max(-v_max, g (q_min - q) / dt), ub = min(v_max, g (q_max - q) / dt)
//   bounds, some limited   lb = -v_max, ub = v_max; on the limited coordinates v (q index i):
//                          lb_v = max(lb_v, g (q_min,v - q_i) / dt), ub_v = min(ub_v, g (q_max,v - q_i) / dt)
//   posture rate           K_q (q_rest - q) for 1-DOF joints; else K_q difference(q, q_rest), Pinocchio's
//
// (solver/control/laws/geometric.py, force.py, feedback.py, solver/control/limits.py), operation by
// operation as numpy does them, so the numbers are the Python path's. The laws' arrays are bound
// once (they are the laws' persistent arrays); z, F_m and q come with each call.

// numpy's maximum / minimum: a NaN in either operand gives NaN
inline double np_max(double a, double b) { return (a >= b || a != a) ? a : b; }
inline double np_min(double a, double b) { return (a <= b || a != a) ? a : b; }

// numpy's mod for a positive divisor: the sign of the divisor, +0 for an exact multiple
inline double np_mod(double a, double b) {
    double r = std::fmod(a, b);
    if (r != 0.0) {
        if ((b < 0) != (r < 0)) r += b;
    } else {
        r = std::copysign(0.0, b);
    }
    return r;
}

double* writable(py::array_t<double>& a, py::ssize_t size, const char* what) {
    if (a.ndim() != 1 || a.shape(0) < size || !(a.flags() & py::array::c_style) || !a.writeable())
        throw std::invalid_argument(std::string(what) + ": a writable contiguous float64 vector is needed");
    return a.mutable_data();
}

class NativeLaws {
  public:
    struct Clamp {
        std::vector<int> i;
        std::vector<double> m;
        void apply(double* rate) const {
            for (size_t k = 0; k < i.size(); ++k) rate[i[k]] = np_min(np_max(rate[i[k]], -m[k]), m[k]);
        }
    };
    struct Geometric {
        std::vector<int> rows, ang;  // its rows; the angular ones among them (positions in rows)
        std::vector<double> gain;
        Clamp clamp;
        py::array_t<double> ff;
    };
    struct Sines {
        std::vector<int> rows;
        std::vector<double> w, t0, t1, phase, off, amp, aw;
        py::array_t<double> ff;
    };
    struct Force {
        int r_lo, f_lo, n;
        std::vector<double> ks, kp;
        Clamp clamp;
        py::array_t<double> Fd, Fdot;
    };

    NativeLaws(py::array_t<double> z_d, py::array_t<double> err, py::array_t<double> err_z,
               py::array_t<double> rate, py::array_t<double> F_d, int nv, int nq)
        : z_d_(z_d), err_(err), err_z_(err_z), rate_(rate), F_d_(F_d), nv_(nv), nq_(nq < 0 ? nv : nq) {
        rows_ = z_d.shape(0);
        n_force_ = F_d.shape(0);
        for (auto* a : {&z_d_, &err_, &err_z_, &rate_}) writable(*a, rows_, "row arrays");
        writable(F_d_, n_force_, "F_d");
        lb_.assign(nv, 0.0);
        ub_.assign(nv, 0.0);
        pr_.assign(nv, 0.0);
    }

    void add_geometric(std::vector<int> rows, std::vector<int> ang, std::vector<double> gain, std::vector<int> clamp_i,
                       std::vector<double> clamp_m, py::array_t<double> ff) {
        const int n = static_cast<int>(rows.size());
        bool ok = static_cast<int>(gain.size()) == n;
        for (int r : rows) ok = ok && r >= 0 && r < rows_;
        for (int a : ang) ok = ok && a >= 0 && a < n;
        if (!ok) throw std::invalid_argument("NativeLaws: geometric rows out of range");
        writable(ff, rows_, "ff");
        check_clamp(clamp_i, clamp_m, n);
        geometric_.push_back({std::move(rows), std::move(ang), std::move(gain), {std::move(clamp_i), std::move(clamp_m)},
                              ff});
    }

    // the plain sine targets of the geometric equalities (SineTargets, solver/control/laws/base.py), per row
    void add_sines(std::vector<int> rows, std::vector<double> w, std::vector<double> t0, std::vector<double> t1,
                   std::vector<double> phase, std::vector<double> off, std::vector<double> amp,
                   std::vector<double> aw, py::array_t<double> ff) {
        const size_t n = rows.size();
        bool ok = w.size() == n && t0.size() == n && t1.size() == n && phase.size() == n && off.size() == n &&
                  amp.size() == n && aw.size() == n;
        for (int r : rows) ok = ok && r >= 0 && r < rows_;
        if (!ok) throw std::invalid_argument("NativeLaws: sine targets of the wrong size");
        writable(ff, rows_, "ff");
        sines_.push_back({std::move(rows), std::move(w), std::move(t0), std::move(t1), std::move(phase), std::move(off),
                          std::move(amp), std::move(aw), ff});
    }

    // the estimators' feedforward, rate -= zdot_u on these rows (solver/control/controller.py)
    void set_feedforward(std::vector<int> rows) {
        for (int r : rows)
            if (r < 0 || r >= rows_) throw std::invalid_argument("NativeLaws: feedforward row out of range");
        ff_rows_ = std::move(rows);
        feedforward_ = true;
    }

    void add_force(int r_lo, int f_lo, int n, std::vector<double> ks, std::vector<double> kp, std::vector<int> clamp_i,
                   std::vector<double> clamp_m, py::array_t<double> Fd, py::array_t<double> Fdot) {
        if (r_lo < 0 || r_lo + n > rows_ || f_lo < 0 || f_lo + n > n_force_ || static_cast<int>(ks.size()) != n ||
            static_cast<int>(kp.size()) != n)
            throw std::invalid_argument("NativeLaws: force rows out of range");
        writable(Fd, n_force_, "Fd");
        writable(Fdot, n_force_, "Fdot");
        check_clamp(clamp_i, clamp_m, n);
        force_.push_back({r_lo, f_lo, n, std::move(ks), std::move(kp), {std::move(clamp_i), std::move(clamp_m)}, Fd,
                          Fdot});
    }

    // JointLimits' first-order bounds when every coordinate is a limited 1-DOF joint (nq = nv)
    void set_bounds(double factor, std::vector<double> v_max, std::vector<double> f_qlo, std::vector<double> f_qhi) {
        if (static_cast<int>(v_max.size()) != nv_ || static_cast<int>(f_qlo.size()) != nv_ ||
            static_cast<int>(f_qhi.size()) != nv_)
            throw std::invalid_argument("NativeLaws: bounds of the wrong size");
        factor_ = factor;
        v_max_ = std::move(v_max);
        f_qlo_ = std::move(f_qlo);
        f_qhi_ = std::move(f_qhi);
        bounds_ = true;
    }

    // the general first-order bounds: a floating base or unlimited joints among the limited ones
    void set_bounds_some(double factor, std::vector<double> v_max, std::vector<int> lim_v, std::vector<int> lim_q,
                         std::vector<double> q_lower_v, std::vector<double> q_upper_v) {
        const size_t k = lim_v.size();
        bool ok = static_cast<int>(v_max.size()) == nv_ && lim_q.size() == k && q_lower_v.size() == k &&
                  q_upper_v.size() == k;
        for (size_t i = 0; ok && i < k; ++i) ok = lim_v[i] >= 0 && lim_v[i] < nv_ && lim_q[i] >= 0 && lim_q[i] < nq_;
        if (!ok) throw std::invalid_argument("NativeLaws: bounds of the wrong size");
        factor_ = factor;
        v_max_ = std::move(v_max);
        lim_v_ = std::move(lim_v);
        lim_q_ = std::move(lim_q);
        f_qlo_ = std::move(q_lower_v);  // here the limits themselves (the general path's operands)
        f_qhi_ = std::move(q_upper_v);
        bounds_ = true;
        some_ = true;
    }

    void set_posture(double gain, std::vector<double> q_rest) {
        if (static_cast<int>(q_rest.size()) != nv_ || nq_ != nv_)
            throw std::invalid_argument("NativeLaws: q_rest of the wrong size");
        posture_gain_ = gain;
        q_rest_ = std::move(q_rest);
        posture_ = true;
    }

    // the posture rate through Pinocchio's difference on the model (a copy of the kinematics' one)
    void set_posture_model(const NativeKinematics& kin, double gain, std::vector<double> q_rest) {
        if (kin.model().nq != nq_ || kin.model().nv != nv_ || static_cast<int>(q_rest.size()) != nq_)
            throw std::invalid_argument("NativeLaws: the posture's model or q_rest has the wrong size");
        model_ = std::make_unique<pin::Model>(kin.model());
        posture_gain_ = gain;
        q_rest_ = std::move(q_rest);
        diff_.resize(nv_);
        posture_ = true;
    }

    bool bounds() const { return bounds_; }
    bool posture() const { return posture_; }

    // the rows of every law, then the bounds and the posture rate where they are compiled
    void run(double t, const Array& z, py::object F_m, const Array& q, py::object zdot_u) {
        if (z.ndim() != 1 || z.shape(0) != rows_) throw std::invalid_argument("z: wrong size");
        const double* zp = z.data();
        double *zd = z_d_.mutable_data(), *er = err_.mutable_data(), *ez = err_z_.mutable_data(),
               *rt = rate_.mutable_data();
        for (auto& sn : sines_) {
            double* ff = sn.ff.mutable_data();
            for (size_t k = 0; k < sn.rows.size(); ++k) {
                const int r = sn.rows[k];
                if (t < sn.t0[k] || t > sn.t1[k]) {  // clamped at the nearer end, at rest
                    const double tc = t < sn.t0[k] ? sn.t0[k] : sn.t1[k];
                    const double arg = sn.w[k] * (tc - sn.t0[k]) + sn.phase[k];
                    const double v = sn.amp[k] * std::sin(arg);
                    zd[r] = sn.off[k] + v;
                    ff[r] = 0.0;
                } else {
                    double arg = sn.w[k] * (t - sn.t0[k]);
                    arg = arg + sn.phase[k];
                    const double v = sn.amp[k] * std::sin(arg);
                    zd[r] = sn.off[k] + v;
                    ff[r] = sn.aw[k] * std::cos(arg);
                }
            }
        }
        constexpr double pi = 3.141592653589793;  // np.pi
        const double two_pi = 2 * pi;
        for (auto& g : geometric_) {
            const double* ff = g.ff.data();
            const int n = static_cast<int>(g.rows.size());
            buf_.resize(n);
            rbuf_.resize(n);
            double *e = buf_.data(), *rate = rbuf_.data();
            for (int k = 0; k < n; ++k) e[k] = zd[g.rows[k]] - zp[g.rows[k]];
            for (int k : g.ang) {
                double a = e[k] + pi;
                a = np_mod(a, two_pi);
                e[k] = a - pi;
            }
            for (int k = 0; k < n; ++k) {
                const int i = g.rows[k];
                er[i] = -e[k];
                ez[i] = er[i];
                double r = g.gain[k] * e[k];
                rate[k] = r + ff[i];
            }
            g.clamp.apply(rate);
            for (int k = 0; k < n; ++k) rt[g.rows[k]] = rate[k];
        }
        if (!force_.empty()) {
            if (F_m.is_none()) throw std::invalid_argument("force rows need F_m");
            Array Fm_a = F_m.cast<Array>();
            if (Fm_a.ndim() != 1 || Fm_a.shape(0) != n_force_) throw std::invalid_argument("F_m: wrong size");
            const double* Fm = Fm_a.data();
            double* Fd_out = F_d_.mutable_data();
            for (auto& f : force_) {
                const double *Fd = f.Fd.data() + f.f_lo, *Fdot = f.Fdot.data() + f.f_lo, *fm = Fm + f.f_lo;
                for (int k = 0; k < f.n; ++k) {
                    const int r = f.r_lo + k;
                    Fd_out[f.f_lo + k] = Fd[k];
                    zd[r] = Fd[k] / f.ks[k];
                    er[r] = fm[k] - Fd[k];
                    ez[r] = er[r] / f.ks[k];
                    double b = Fd[k] - fm[k];
                    b = f.kp[k] * b;
                    b = b + Fdot[k];
                    rt[r] = b / f.ks[k];
                }
                f.clamp.apply(rt + f.r_lo);
            }
        }
        if (feedforward_ && !zdot_u.is_none()) {
            Array zu_a = zdot_u.cast<Array>();
            if (zu_a.ndim() != 1 || zu_a.shape(0) != rows_) throw std::invalid_argument("zdot_u: wrong size");
            const double* zu = zu_a.data();
            for (int r : ff_rows_) rt[r] = rt[r] - zu[r];
        }
        if (bounds_ || posture_) {
            if (q.ndim() != 1 || q.shape(0) != nq_) throw std::invalid_argument("q: wrong size");
            const double* qp = q.data();
            if (bounds_ && some_) {
                for (int i = 0; i < nv_; ++i) {
                    lb_[i] = -v_max_[i];
                    ub_[i] = v_max_[i];
                }
                for (size_t k = 0; k < lim_v_.size(); ++k) {
                    const int v = lim_v_[k];
                    const double qi = qp[lim_q_[k]];
                    double lo = f_qlo_[k] - qi, hi = f_qhi_[k] - qi;
                    lo = lo * factor_;
                    hi = hi * factor_;
                    lb_[v] = np_max(lb_[v], lo);
                    ub_[v] = np_min(ub_[v], hi);
                }
                bool crossed = false;
                for (int i = 0; i < nv_; ++i) crossed |= lb_[i] > ub_[i];
                if (crossed)
                    for (int i = 0; i < nv_; ++i) {
                        lb_[i] = np_min(lb_[i], v_max_[i]);
                        ub_[i] = np_max(ub_[i], -v_max_[i]);
                    }
            } else if (bounds_) {
                bool crossed = false;
                for (int i = 0; i < nv_; ++i) {
                    const double fq = factor_ * qp[i];
                    lb_[i] = np_max(-v_max_[i], f_qlo_[i] - fq);
                    ub_[i] = np_min(v_max_[i], f_qhi_[i] - fq);
                    crossed |= lb_[i] > ub_[i];
                }
                if (crossed)  // beyond a limit by more than v_max dt already: move back at v_max
                    for (int i = 0; i < nv_; ++i) {
                        lb_[i] = np_min(lb_[i], v_max_[i]);
                        ub_[i] = np_max(ub_[i], -v_max_[i]);
                    }
            }
            if (posture_ && model_) {
                Eigen::Map<const Eigen::VectorXd> qv(qp, nq_), qr(q_rest_.data(), nq_);
                pin::difference(*model_, qv, qr, diff_);
                for (int i = 0; i < nv_; ++i) pr_[i] = posture_gain_ * diff_(i);
            } else if (posture_) {
                for (int i = 0; i < nv_; ++i) pr_[i] = posture_gain_ * (q_rest_[i] - qp[i]);
            }
        }
    }

    py::tuple state() const {  // (lb, ub, posture rate) of the last run, for the ticks Python decides
        return py::make_tuple(py::array_t<double>(nv_, lb_.data()), py::array_t<double>(nv_, ub_.data()),
                              py::array_t<double>(nv_, pr_.data()));
    }

    const double* rate() const { return rate_.data(); }
    const double* err_z() const { return err_z_.data(); }
    const double* lb() const { return lb_.data(); }
    const double* ub() const { return ub_.data(); }
    const double* pr() const { return pr_.data(); }

  private:
    static void check_clamp(const std::vector<int>& i, const std::vector<double>& m, int n) {
        if (i.size() != m.size()) throw std::invalid_argument("NativeLaws: clamp sizes differ");
        for (int k : i)
            if (k < 0 || k >= n) throw std::invalid_argument("NativeLaws: clamp row out of range");
    }

    py::array_t<double> z_d_, err_, err_z_, rate_, F_d_;
    int nv_, nq_;
    bool some_ = false;
    std::vector<int> lim_v_, lim_q_;
    std::unique_ptr<pin::Model> model_;
    Eigen::VectorXd diff_;
    py::ssize_t rows_, n_force_;
    std::vector<Geometric> geometric_;
    std::vector<Force> force_;
    std::vector<Sines> sines_;
    std::vector<double> buf_, rbuf_;
    std::vector<int> ff_rows_;
    bool feedforward_ = false;
    bool bounds_ = false, posture_ = false;
    double factor_ = 0.0, posture_gain_ = 0.0;
    std::vector<double> v_max_, f_qlo_, f_qhi_, q_rest_, lb_, ub_, pr_;
};

// The priority levels in closed form (solver/control/controller.py QPController.levels and
// solver/control/hierarchy.py solve_raw with solver/control/qp.py solve_level, their common case:
// equality rows only, the closed-form shortcut on). Level p, with its equality rows Je of J_Z,
// weights W, rates, Tikhonov and posture diagonal H0, the Levenberg-Marquardt term and the posture
// rate:
//
//     H = H0 + Je^T W Je + lm (e^T W e) diag(w_q),   g = -Je^T W rate - posture_diag .* posture_rate
//     x = argmin 1/2 x^T H x + g^T x  s.t.  A x = b      (the KKT system; Cholesky without holds)
//
// where A x = b holds the rows of the levels above at the values they reached; holds that are
// dependent or nearly so (more rows than joints, or rcond(A A^T) small) are split by an SVD as
// split_holds does (the strong directions held exactly, the weak ones as a penalty). A tick is
// settled here when every level's point lies inside the variable bounds (to 1e-9); otherwise
// solve() returns settled = false and the Python path decides the whole tick (the QP solver,
// relaxation, fallback, non-finite data): those ticks are then exactly the Python path's.
class NativeHierarchy {
  public:
    struct Level {
        std::vector<int> eq;       // its equality rows (flat row indices)
        Eigen::VectorXd w, H0;     // their weights; the diagonal of its constant Hessian part
        bool posture;              // the posture is in this level
        std::vector<int> hold_joints;  // joints held below it (the posture above lower levels)
        std::vector<int> ineq;     // its inequality rows (rate_lo <= J_i x <= rate_hi)
    };

    NativeHierarchy(const std::vector<py::tuple>& levels, Eigen::VectorXd posture_diag, Eigen::VectorXd w_q,
                    double lm_damping)
        : posture_(std::move(posture_diag)), w_q_(std::move(w_q)), lm_(lm_damping) {
        nv_ = static_cast<int>(w_q_.size());
        if (posture_.size() != nv_) throw std::invalid_argument("NativeHierarchy: posture and w_q differ in size");
        for (const auto& t : levels) {
            Level lv{t[0].cast<std::vector<int>>(), t[1].cast<Eigen::VectorXd>(), t[2].cast<Eigen::VectorXd>(),
                     t[3].cast<bool>(), t[4].cast<std::vector<int>>(),
                     t.size() > 5 ? t[5].cast<std::vector<int>>() : std::vector<int>{}};
            if (lv.w.size() != static_cast<Eigen::Index>(lv.eq.size()) || lv.H0.size() != nv_)
                throw std::invalid_argument("NativeHierarchy: a level's sizes differ");
            for (int j : lv.hold_joints)
                if (j < 0 || j >= nv_) throw std::invalid_argument("NativeHierarchy: held joint out of range");
            n_ineq_ += static_cast<int>(lv.ineq.size());
            levels_.push_back(std::move(lv));
        }
        if (levels_.empty()) throw std::invalid_argument("NativeHierarchy: no level");
    }

    // The levels on rows the laws filled in Python: (settled, flags); see levels_solve.
    py::tuple solve(const Array& J, const Array& rate, const Array& err_z, py::object rate_lo, py::object rate_hi,
                    py::object posture_rate, const Array& lb, const Array& ub, py::array_t<double> x_out,
                    py::object hard_C, py::object hard_l, py::object hard_u) {
        const int n = nv_;
        if (J.ndim() != 2 || J.shape(1) != n) throw std::invalid_argument("J has the wrong shape");
        const py::ssize_t rows = J.shape(0);
        if (rate.shape(0) != rows || err_z.shape(0) != rows) throw std::invalid_argument("rate, err_z: wrong size");
        if (lb.shape(0) != n || ub.shape(0) != n) throw std::invalid_argument("bounds: wrong size");
        const double* pr = nullptr;
        Array a, a_lo, a_hi;
        if (!posture_rate.is_none()) {
            a = posture_rate.cast<Array>();
            if (a.ndim() != 1 || a.shape(0) != n) throw std::invalid_argument("posture rate: wrong size");
            pr = a.data();
        }
        const double *lo = nullptr, *hi = nullptr;
        if (n_ineq_) {
            if (rate_lo.is_none() || rate_hi.is_none())
                throw std::invalid_argument("the plan has inequality rows: give rate_lo, rate_hi");
            a_lo = rate_lo.cast<Array>();
            a_hi = rate_hi.cast<Array>();
            if (a_lo.shape(0) != rows || a_hi.shape(0) != rows) throw std::invalid_argument("rate_lo, rate_hi: wrong size");
            lo = a_lo.data();
            hi = a_hi.data();
        }
        n_hard_ = 0;
        if (!hard_C.is_none()) {  // the hard rows (torque limits, hard collision rows): first in C, never softened
            const Eigen::MatrixXd C = hard_C.cast<Eigen::MatrixXd>();
            const Eigen::VectorXd hl = hard_l.cast<Eigen::VectorXd>(), hu = hard_u.cast<Eigen::VectorXd>();
            if (C.cols() != n || hl.size() != C.rows() || hu.size() != C.rows())
                throw std::invalid_argument("hard rows: wrong size");
            n_hard_ = static_cast<int>(C.rows());
            hard_C_ = C;
            hard_l_ = hl;
            hard_u_ = hu;
        }
        auto [settled, flags] = levels_solve(J.data(), rows, rate.data(), err_z.data(), lo, hi, pr, lb.data(),
                                             ub.data(), writable(x_out, n, "x"));
        n_hard_ = 0;
        return py::make_tuple(settled, flags);
    }

    // One call for the tick after the targets: the laws' rows, the bounds and the posture rate (where
    // ``laws`` compiles them; else ``lb``, ``ub``, ``posture_rate`` from Python), then the levels.
    py::tuple tick(NativeLaws& laws, double t, const Array& z, py::object F_m, const Array& q, py::object zdot_u,
                   const Array& J,
                   py::object posture_rate, py::object lb, py::object ub, py::array_t<double> x_out) {
        const int n = nv_;
        if (n_ineq_) throw std::invalid_argument("the compiled laws have no inequality rows");
        laws.run(t, z, F_m, q, zdot_u);
        if (J.ndim() != 2 || J.shape(1) != n || J.shape(0) != z.shape(0)) throw std::invalid_argument("J has the wrong shape");
        Array a_pr, a_lb, a_ub;
        const double *pr = laws.posture() ? laws.pr() : nullptr, *l = laws.lb(), *u = laws.ub();
        if (!laws.posture() && !posture_rate.is_none()) {
            a_pr = posture_rate.cast<Array>();
            if (a_pr.ndim() != 1 || a_pr.shape(0) != n) throw std::invalid_argument("posture rate: wrong size");
            pr = a_pr.data();
        }
        if (!laws.bounds()) {
            if (lb.is_none() || ub.is_none()) throw std::invalid_argument("the bounds are not compiled: give lb, ub");
            a_lb = lb.cast<Array>();
            a_ub = ub.cast<Array>();
            if (a_lb.shape(0) != n || a_ub.shape(0) != n) throw std::invalid_argument("bounds: wrong size");
            l = a_lb.data();
            u = a_ub.data();
        }
        const py::ssize_t rows = J.shape(0);
        auto [settled, flags] = levels_solve(J.data(), rows, laws.rate(), laws.err_z(), nullptr, nullptr, pr, l, u,
                                             writable(x_out, n, "x"));
        return py::make_tuple(settled, flags);
    }

    // Solve the levels' QPs here (piqp, qp_level.cpp) when the Python path's solver is the same piqp;
    // false: a tick that needs a QP is handed back (the Python path solves it).
    void set_qp(bool on) { qp_ = on; }

  private:
    static constexpr int LIMIT = 1, QP = 8, RETRY = 16;  // solver/control/status.py Flag

    // solver/control/hierarchy.py solve_raw with qp.py solve_level, level by level: the closed form
    // (the KKT system on the holds, split by an SVD where they are dependent), kept where it is inside
    // the bounds and this and the higher levels' inequalities; else piqp's dense QP (qp_level.cpp) with
    // the same settings and retry as QPBackend. (true, flags) when every level solved so (status
    // optimal); (false, 0) for what the Python path does otherwise (a QP that fails twice: daqp, then
    // relaxation or fallback; non-finite data; a failed factorisation): it solves the tick again.
    std::pair<bool, int> levels_solve(const double* J, py::ssize_t rows, const double* rate, const double* err_z,
                                      const double* rlo, const double* rhi, const double* prp, const double* lbp,
                                      const double* ubp, double* x_out) {
        const int n = nv_;
        Eigen::Map<const RowMat> Jm(J, rows, n);
        Eigen::Map<const Eigen::VectorXd> l(lbp, n), u(ubp, n);
        lb_ = l;
        ub_ = u;
        Eigen::VectorXd pr;
        if (prp != nullptr) pr = Eigen::Map<const Eigen::VectorXd>(prp, n);
        const double nan = std::numeric_limits<double>::quiet_NaN();
        int m_A = 0;  // rows held so far
        int m_C = n_hard_;  // inequality rows so far: the hard rows, this and the higher levels'
        A_.resize(0, n);
        b_.resize(0);
        C_.resize(m_C, n);
        cl_.resize(m_C);
        cu_.resize(m_C);
        if (m_C) {
            C_ = hard_C_;
            cl_ = hard_l_;
            cu_ = hard_u_;
            // qp.py check_finite, on the hard rows as the first level sees them
            if (!C_.allFinite() || cl_.hasNaN() || cu_.hasNaN()) return {false, 0};
        }
        Eigen::VectorXd x;
        double slack = nan;
        bool slack_known = false;
        int flags = 0;
        for (size_t p = 0; p < levels_.size(); ++p) {
            const Level& lv = levels_[p];
            const int m = static_cast<int>(lv.eq.size());
            const int n_in = static_cast<int>(lv.ineq.size());
            if (n_in) {
                C_.conservativeResize(m_C + n_in, n);
                cl_.conservativeResize(m_C + n_in);
                cu_.conservativeResize(m_C + n_in);
                for (int k = 0; k < n_in; ++k) {
                    const int i = lv.ineq[k];
                    if (i < 0 || i >= rows) throw std::invalid_argument("row index out of range");
                    C_.row(m_C + k) = Jm.row(i);
                    cl_(m_C + k) = rlo[i];
                    cu_(m_C + k) = rhi[i];
                }
                m_C += n_in;
                // qp.py check_finite: C finite, l and u not NaN (infinite bounds are legitimate)
                if (!C_.bottomRows(n_in).allFinite() || cl_.tail(n_in).hasNaN() || cu_.tail(n_in).hasNaN())
                    return {false, 0};
            }
            Je_.resize(m, n);
            Eigen::VectorXd r(m), e(m);
            for (int k = 0; k < m; ++k) {
                const int i = lv.eq[k];
                if (i < 0 || i >= rows) throw std::invalid_argument("row index out of range");
                Je_.row(k) = Jm.row(i);
                r(k) = rate[i];
                e(k) = err_z[i];
            }
            // H = Je^T W Je as a symmetric rank-m update (half the products of a general one), its
            // upper triangle mirrored: the KKT system reads the whole of it
            sJ_ = lv.w.array().sqrt().matrix().asDiagonal() * Je_;
            H_.setZero(n, n);
            H_.selfadjointView<Eigen::Lower>().rankUpdate(sJ_.transpose());
            H_.triangularView<Eigen::StrictlyUpper>() = H_.transpose();
            H_.diagonal() += lv.H0;
            g_ = -(Je_.transpose() * (lv.w.array() * r.array()).matrix());
            Eigen::VectorXd& g = g_;
            if (m && lm_ != 0.0) H_.diagonal() += (lm_ * e.dot((lv.w.array() * e.array()).matrix())) * w_q_;
            if (lv.posture) {
                if (pr.size() != n) throw std::invalid_argument("the posture's level needs the posture rate");
                g -= (posture_.array() * pr.array()).matrix();
            }
            if (!std::isfinite(g.dot(g) + H_.trace())) return {false, 0};
            if (m_A == 0) {
                Ah_.resize(0, n);  // nothing held: the QP below has no equality rows
                bh_.resize(0);
                llt_.compute(H_);
                if (llt_.info() != Eigen::Success) return {false, 0};
                x = llt_.solve(-g);
            } else {
                // Python keeps the holds as they are when LAPACK's estimate rcond(A A^T) > 10 HOLD_RTOL^2
                // = 1e-7 (with m max diag(G) for its 1-norm); here the same estimate, with a margin of 2
                // (between the two thresholds the split below keeps every direction: the same holds)
                bool split = m_A > n;
                if (!split) {
                    G_.noalias() = A_ * A_.transpose();
                    llt_.compute(G_);
                    split = llt_.info() != Eigen::Success;
                    if (!split) {
                        const double anorm = m_A * G_.diagonal().maxCoeff();
                        split = !(Eigen::internal::rcond_estimate_helper(anorm, llt_) > 2e-7);
                    }
                }
                if (split) {
                    if (!split_holds(n)) return {false, 0};
                } else {
                    Ah_ = A_;
                    bh_ = b_;
                }
                const int mh = static_cast<int>(Ah_.rows());
                if (mh == 0) {  // no direction left to hold (all weak, or A = 0): the penalised level alone
                    llt_.compute(H_);
                    if (llt_.info() != Eigen::Success) return {false, 0};
                    x = llt_.solve(-g_);
                } else {
                    K_.setZero(n + mh, n + mh);
                    K_.topLeftCorner(n, n) = H_;
                    K_.topRightCorner(n, mh) = Ah_.transpose();
                    K_.bottomLeftCorner(mh, n) = Ah_;
                    K_.bottomRightCorner(mh, mh).diagonal().setConstant(-KKT_REG);
                    Eigen::VectorXd rhs(n + mh);
                    rhs << -g_, bh_;
                    lu_.compute(K_);
                    x = lu_.solve(rhs).head(n);
                }
            }
            if (!x.allFinite()) return {false, 0};
            // qp.py solve_level's shortcut: the closed form, if inside the bounds and the rows
            double s0 = std::numeric_limits<double>::infinity();
            for (int i = 0; i < n; ++i) s0 = std::min(s0, std::min(x(i) - l(i), u(i) - x(i)));
            bool inside = s0 >= -FEAS_TOL;
            if (inside && m_C) {
                const Eigen::VectorXd Cx = C_ * x;
                for (int k = 0; k < m_C && inside; ++k)
                    inside = !(Cx(k) < cl_(k) - FEAS_TOL) && !(Cx(k) > cu_(k) + FEAS_TOL);
            }
            if (inside) {
                slack = s0;
                slack_known = true;
            } else {
                if (!qp_) return {false, 0};  // QPs on the Python path (another solver, or another piqp)
                const QPOutcome got = solve_qp(H_, g_, Ah_, bh_, C_, cl_, cu_, lb_, ub_, xq_);
                if (got != QPOutcome::SOLVED && got != QPOutcome::SOLVED_ON_RETRY) return {false, 0};
                flags |= QP | (got == QPOutcome::SOLVED_ON_RETRY ? RETRY : 0);
                x = xq_;
                slack_known = false;
            }
            if (p + 1 == levels_.size()) break;
            const int add = m + static_cast<int>(lv.hold_joints.size());
            if (add) {  // this level's rows are held below at what they reached
                A_.conservativeResize(m_A + add, n);
                b_.conservativeResize(m_A + add);
                A_.middleRows(m_A, m) = Je_;
                b_.segment(m_A, m) = Je_ * x;
                for (size_t k = 0; k < lv.hold_joints.size(); ++k) {
                    A_.row(m_A + m + k).setZero();
                    A_(m_A + m + k, lv.hold_joints[k]) = 1.0;
                    b_(m_A + m + k) = x(lv.hold_joints[k]);
                }
                m_A += add;
            }
            if (n_in) {  // this level's inequalities, widened to what they reached, bind the levels below
                const Eigen::VectorXd a = C_.bottomRows(n_in) * x;
                cl_.tail(n_in) = cl_.tail(n_in).cwiseMin(a);
                cu_.tail(n_in) = cu_.tail(n_in).cwiseMax(a);
            }
        }
        if (!slack_known) {
            slack = std::numeric_limits<double>::infinity();
            for (int i = 0; i < n; ++i) slack = std::min(slack, std::min(x(i) - l(i), u(i) - x(i)));
        }
        if (std::isnan(slack) || slack == -std::numeric_limits<double>::infinity()) return {false, 0};
        if (slack <= ((flags & QP) ? QP_BOUND_TOL : BOUND_TOL)) {
            flags |= LIMIT;
            if (slack < 0.0) x = x.cwiseMax(l).cwiseMin(u);
        }
        std::copy(x.data(), x.data() + n, x_out);
        return {true, flags};
    }

    // solver/control/qp.py split_holds: A = U S V^T, c = S^-1 U^T b; the directions with S_i >= HOLD_RTOL
    // S_max are held exactly (V_i^T x = c_i, into Ah_, bh_), the weaker ones cost HOLD_PENALTY S_i^2
    // (V_i^T x - c_i)^2 (added to H_, g_). False if the SVD fails.
    bool split_holds(int n) {
        svd_.compute(A_, Eigen::ComputeThinU | Eigen::ComputeThinV);
        if (svd_.info() != Eigen::Success) return false;
        const Eigen::VectorXd& S = svd_.singularValues();
        const Eigen::MatrixXd &U = svd_.matrixU(), &V = svd_.matrixV();
        Ah_.resize(0, n);
        bh_.resize(0);
        if (!S.size() || !(S(0) > 0)) return true;
        const Eigen::VectorXd c = (U.transpose() * b_).cwiseQuotient((S.array() > 0).select(S, 1.0).matrix());
        int strong = 0;
        for (Eigen::Index i = 0; i < S.size(); ++i) strong += S(i) >= HOLD_RTOL * S(0);
        Ah_.resize(strong, n);
        bh_.resize(strong);
        int k = 0;
        for (Eigen::Index i = 0; i < S.size(); ++i) {
            if (S(i) >= HOLD_RTOL * S(0)) {
                Ah_.row(k) = V.col(i).transpose();
                bh_(k++) = c(i);
            } else if (S(i) > 0) {
                const double w = HOLD_PENALTY * S(i) * S(i);
                H_.noalias() += w * V.col(i) * V.col(i).transpose();
                g_.noalias() -= (w * c(i)) * V.col(i);
            }
        }
        return true;
    }

    static constexpr double HOLD_RTOL = 1e-4;     // solver/control/qp.py HOLD_RTOL
    static constexpr double HOLD_PENALTY = 1e10;  // solver/control/qp.py HOLD_PENALTY
    static constexpr double FEAS_TOL = 1e-9;   // solver/control/qp.py _FEAS_TOL
    static constexpr double KKT_REG = 1e-14;   // solver/control/qp.py _KKT_REG
    static constexpr double BOUND_TOL = 1e-9;     // solver/control/hierarchy.py BOUND_TOL
    static constexpr double QP_BOUND_TOL = 1e-6;  // solver/control/hierarchy.py QP_BOUND_TOL
    std::vector<Level> levels_;
    int n_ineq_ = 0;
    int n_hard_ = 0;  // hard rows of this solve (solve's hard_C)
    Eigen::MatrixXd hard_C_;
    Eigen::VectorXd hard_l_, hard_u_;
    bool qp_ = false;  // the levels' QPs here (set_qp); else a tick that needs one goes to Python
    Eigen::MatrixXd C_;
    Eigen::VectorXd cl_, cu_, lb_, ub_, xq_;
    Eigen::VectorXd posture_, w_q_;
    double lm_;
    int nv_;
    Eigen::MatrixXd Je_, sJ_, H_, A_, G_, K_, Ah_;
    Eigen::VectorXd b_, bh_, g_;
    Eigen::BDCSVD<Eigen::MatrixXd> svd_;
    Eigen::LLT<Eigen::MatrixXd> llt_;
    Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
};

// ------------------------------------------------------------------------------------------------
// The MuJoCo plant's joint servo, one physics substep h (solver/plants/mujoco/servo.py, whose
// Python loop is the reference): the reference integrates the command, stays within the tracking
// band of the measured joints, and gives the joint accelerations of the computed-torque law,
//
//   velocity (order 1)       v_ref = qdot_cmd,            a = K_p (q_ref - q) + K_d (v_ref - qdot)
//   acceleration (order 2)   v_ref <- v_ref + qddot_cmd h, a = qddot_cmd + K_p (q_ref - q) + K_d (v_ref - qdot)
//   both                     q_ref <- clip(q_ref + v_ref h, q - band, q + band)
//
// (tau = M a + h(q, qdot) is MuJoCo's mj_mulM and qfrc_bias, in Python). The arrays are bound once:
// the reference, the views of MuJoCo's qpos and qvel of the actuated joints, and the view of a
// that it writes.
class ServoLaw {
  public:
    ServoLaw(py::array_t<double> q_ref, py::array_t<double> v_ref, py::array_t<double> q, py::array_t<double> qdot,
             py::array_t<double> a, double h, double kp, double kd, double band)
        : q_ref_(q_ref), v_ref_(v_ref), q_(q), qdot_(qdot), a_(a), h_(h), kp_(kp), kd_(kd), band_(band) {
        n_ = q_ref.shape(0);
        writable(q_ref_, n_, "q_ref");
        writable(v_ref_, n_, "v_ref");
        writable(a_, n_, "a");
        for (auto* v : {&q_, &qdot_})
            if (v->ndim() != 1 || v->shape(0) != n_ || !(v->flags() & py::array::c_style))
                throw std::invalid_argument("ServoLaw: the joints' views must be contiguous vectors of the servo's size");
    }

    void substep(const Array& x, int order) {
        if (x.ndim() != 1 || x.shape(0) != n_) throw std::invalid_argument("ServoLaw: the command has the wrong size");
        const double *c = x.data(), *q = q_.data(), *v = qdot_.data();
        double *qr = q_ref_.mutable_data(), *vr = v_ref_.mutable_data(), *a = a_.mutable_data();
        for (py::ssize_t i = 0; i < n_; ++i) {
            if (order == 1) {
                vr[i] = c[i];
            } else {
                const double dv = c[i] * h_;
                vr[i] = vr[i] + dv;
            }
            double t = vr[i] * h_;
            t = qr[i] + t;
            const double lo = q[i] - band_, hi = q[i] + band_;
            qr[i] = np_min(np_max(t, lo), hi);
            const double p = kp_ * (qr[i] - q[i]);
            const double d = kd_ * (vr[i] - v[i]);
            a[i] = order == 1 ? p + d : (c[i] + p) + d;
        }
    }

  private:
    py::array_t<double> q_ref_, v_ref_, q_, qdot_, a_;
    double h_, kp_, kd_, band_;
    py::ssize_t n_;
};

PYBIND11_MODULE(_tick, m) {
    m.doc() = "taskspec's compiled tick (see solver/native/src/tick.cpp)";
    m.attr("POSE") = static_cast<int>(POSE);
    m.attr("DISTANCE") = static_cast<int>(DISTANCE);
    m.attr("CYLINDRICAL") = static_cast<int>(CYLINDRICAL);
    m.attr("SPHERICAL") = static_cast<int>(SPHERICAL);
    m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
    m.attr("PIQP_VERSION") = taskspec::piqp_version();
    m.attr("DAQP_VERSION") = taskspec::daqp_version();
    // one level's QP alone (qp_level.cpp): (outcome 0 solved, 1 on retry, 2 failed, 3 not built, x);
    // A and C may have zero rows
    m.def("solve_qp", [](const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
                         const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
                         const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub) {
        const auto n = H.rows();
        if (H.cols() != n || g.size() != n || lb.size() != n || ub.size() != n || A.cols() != n || C.cols() != n ||
            b.size() != A.rows() || l.size() != C.rows() || u.size() != C.rows())
            throw std::invalid_argument("solve_qp: the sizes differ");
        Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
        const QPOutcome got = solve_qp(H, g, A, b, C, l, u, lb, ub, x);
        return py::make_tuple(static_cast<int>(got), x);
    }, py::arg("H"), py::arg("g"), py::arg("A"), py::arg("b"), py::arg("C"), py::arg("l"), py::arg("u"),
       py::arg("lb"), py::arg("ub"));
    py::class_<NativeKinematics>(m, "NativeKinematics")
        .def(py::init<const std::vector<py::tuple>&, const std::vector<py::tuple>&, int, int>(),
             py::arg("joints"), py::arg("features"), py::arg("nq"), py::arg("nv"))
        .def("bind", &NativeKinematics::bind)
        .def("robot_features", &NativeKinematics::robot_features)
        .def("add_plan", &NativeKinematics::add_plan)
        .def("set_partial", &NativeKinematics::set_partial)
        .def("set_world", &NativeKinematics::set_world)
        .def("update", &NativeKinematics::update, py::arg("q"), py::arg("partial") = false);
    py::class_<NativeHierarchy>(m, "NativeHierarchy")
        .def(py::init<const std::vector<py::tuple>&, Eigen::VectorXd, Eigen::VectorXd, double>(),
             py::arg("levels"), py::arg("posture_diag"), py::arg("w_q"), py::arg("lm_damping"))
        .def("solve", &NativeHierarchy::solve, py::arg("J"), py::arg("rate"), py::arg("err_z"), py::arg("rate_lo"),
             py::arg("rate_hi"), py::arg("posture_rate"), py::arg("lb"), py::arg("ub"), py::arg("x"),
             py::arg("hard_C") = py::none(), py::arg("hard_l") = py::none(), py::arg("hard_u") = py::none())
        .def("set_qp", &NativeHierarchy::set_qp)
        .def("tick", &NativeHierarchy::tick, py::arg("laws"), py::arg("t"), py::arg("z"), py::arg("F_m"), py::arg("q"),
             py::arg("zdot_u"), py::arg("J"),
             py::arg("posture_rate"), py::arg("lb"), py::arg("ub"), py::arg("x"));
    py::class_<ServoLaw>(m, "ServoLaw")
        .def(py::init<py::array_t<double>, py::array_t<double>, py::array_t<double>, py::array_t<double>,
                      py::array_t<double>, double, double, double, double>(),
             py::arg("q_ref"), py::arg("v_ref"), py::arg("q"), py::arg("qdot"), py::arg("a"), py::arg("h"),
             py::arg("kp"), py::arg("kd"), py::arg("band"))
        .def("substep", &ServoLaw::substep, py::arg("x"), py::arg("order"));
    py::class_<NativeLaws>(m, "NativeLaws")
        .def(py::init<py::array_t<double>, py::array_t<double>, py::array_t<double>, py::array_t<double>,
                      py::array_t<double>, int, int>(),
             py::arg("z_d"), py::arg("err"), py::arg("err_z"), py::arg("rate"), py::arg("F_d"), py::arg("nv"),
             py::arg("nq") = -1)
        .def("add_geometric", &NativeLaws::add_geometric)
        .def("add_force", &NativeLaws::add_force)
        .def("set_bounds", &NativeLaws::set_bounds)
        .def("set_bounds_some", &NativeLaws::set_bounds_some)
        .def("set_posture", &NativeLaws::set_posture)
        .def("set_posture_model", &NativeLaws::set_posture_model)
        .def_property_readonly("bounds", &NativeLaws::bounds)
        .def_property_readonly("posture", &NativeLaws::posture)
        .def("set_feedforward", &NativeLaws::set_feedforward)
        .def("add_sines", &NativeLaws::add_sines)
        .def("run", &NativeLaws::run, py::arg("t"), py::arg("z"), py::arg("F_m"), py::arg("q"),
             py::arg("zdot_u") = py::none())
        .def("state", &NativeLaws::state);
}
