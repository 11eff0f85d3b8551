// taskspec's compiled tick: the controller side of a tick in native code, against Pinocchio's headers.
//
// This file holds the kinematics stage (paper II, eqs. 3-6): one call computes the joint Jacobians,
// the world pose and LOCAL_WORLD_ALIGNED Jacobian of every robot-attached feature frame, and the
// rows z, J_Z of every constraint whose chart has a compiled twin (pose, distance). It writes into
// numpy buffers that the Python Kinematics owns, so the rest of the tick reads the same arrays on
// either path. Python stays the reference implementation (solver/control/kinematics.py and
// solver/compile/charts/): the formulas here are the same, and tests compare the two paths.
//
// The Pinocchio model is rebuilt here from the Python model's joints and frames (kind, parent,
// placement, axis): only Pinocchio's headers are used, so the extension does not depend on the
// binary layout of the `pin` wheel's Python objects or libraries.

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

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

// The priority levels in closed form (solver/control/controller.py QPController.levels and
// solver/control/hierarchy.py solve_raw with solver/control/qp.py solve_level, their common case:
// equality rows only, the closed-form shortcut on). Level p, with its equality rows Je of J_Z,
// weights W, rates, Tikhonov and posture diagonal H0, the Levenberg-Marquardt term and the posture
// rate:
//
//     H = H0 + Je^T W Je + lm (e^T W e) diag(w_q),   g = -Je^T W rate - posture_diag .* posture_rate
//     x = argmin 1/2 x^T H x + g^T x  s.t.  A x = b      (the KKT system; Cholesky without holds)
//
// where A x = b holds the rows of the levels above at the values they reached. A tick is settled
// here when every level's point lies inside the variable bounds (to 1e-9) and the holds are well
// conditioned; otherwise solve() returns settled = false and the Python path decides the whole
// tick (the QP solver, relaxation, fallback, the SVD of nearly dependent holds, non-finite data):
// those ticks are then exactly the Python path's.
class NativeHierarchy {
  public:
    struct Level {
        std::vector<int> eq;       // its equality rows (flat row indices)
        Eigen::VectorXd w, H0;     // their weights; the diagonal of its constant Hessian part
        bool posture;              // the posture is in this level
        std::vector<int> hold_joints;  // joints held below it (the posture above lower levels)
    };

    NativeHierarchy(const std::vector<py::tuple>& levels, Eigen::VectorXd posture_diag, Eigen::VectorXd w_q,
                    double lm_damping)
        : posture_(std::move(posture_diag)), w_q_(std::move(w_q)), lm_(lm_damping) {
        nv_ = static_cast<int>(w_q_.size());
        if (posture_.size() != nv_) throw std::invalid_argument("NativeHierarchy: posture and w_q differ in size");
        for (const auto& t : levels) {
            Level lv{t[0].cast<std::vector<int>>(), t[1].cast<Eigen::VectorXd>(), t[2].cast<Eigen::VectorXd>(),
                     t[3].cast<bool>(), t[4].cast<std::vector<int>>()};
            if (lv.w.size() != static_cast<Eigen::Index>(lv.eq.size()) || lv.H0.size() != nv_)
                throw std::invalid_argument("NativeHierarchy: a level's sizes differ");
            for (int j : lv.hold_joints)
                if (j < 0 || j >= nv_) throw std::invalid_argument("NativeHierarchy: held joint out of range");
            levels_.push_back(std::move(lv));
        }
        if (levels_.empty()) throw std::invalid_argument("NativeHierarchy: no level");
    }

    py::tuple solve(const Array& J, const Array& rate, const Array& err_z, py::object posture_rate,
                    const Array& lb, const Array& ub, py::array_t<double> x_out) {
        const int n = nv_;
        if (J.ndim() != 2 || J.shape(1) != n) throw std::invalid_argument("J has the wrong shape");
        const py::ssize_t rows = J.shape(0);
        if (rate.shape(0) != rows || err_z.shape(0) != rows) throw std::invalid_argument("rate, err_z: wrong size");
        if (lb.shape(0) != n || ub.shape(0) != n || x_out.shape(0) != n) throw std::invalid_argument("bounds: wrong size");
        Eigen::Map<const RowMat> Jm(J.data(), rows, n);
        Eigen::Map<const Eigen::VectorXd> l(lb.data(), n), u(ub.data(), n);
        Eigen::VectorXd pr;
        if (!posture_rate.is_none()) {
            Array a = posture_rate.cast<Array>();
            if (a.ndim() != 1 || a.shape(0) != n) throw std::invalid_argument("posture rate: wrong size");
            pr = Eigen::Map<const Eigen::VectorXd>(a.data(), n);
        }
        const double nan = std::numeric_limits<double>::quiet_NaN();
        int m_A = 0;  // rows held so far
        A_.resize(0, n);
        b_.resize(0);
        Eigen::VectorXd x;
        double slack = nan;
        for (size_t p = 0; p < levels_.size(); ++p) {
            const Level& lv = levels_[p];
            const int m = static_cast<int>(lv.eq.size());
            Je_.resize(m, n);
            Eigen::VectorXd r(m), e(m);
            for (int k = 0; k < m; ++k) {
                const int i = lv.eq[k];
                if (i < 0 || i >= rows) throw std::invalid_argument("row index out of range");
                Je_.row(k) = Jm.row(i);
                r(k) = rate.data()[i];
                e(k) = err_z.data()[i];
            }
            // H = Je^T W Je as a symmetric rank-m update (half the products of a general one), its
            // upper triangle mirrored: the KKT system reads the whole of it
            sJ_ = lv.w.array().sqrt().matrix().asDiagonal() * Je_;
            H_.setZero(n, n);
            H_.selfadjointView<Eigen::Lower>().rankUpdate(sJ_.transpose());
            H_.triangularView<Eigen::StrictlyUpper>() = H_.transpose();
            H_.diagonal() += lv.H0;
            Eigen::VectorXd g = -(Je_.transpose() * (lv.w.array() * r.array()).matrix());
            if (m && lm_ != 0.0) H_.diagonal() += (lm_ * e.dot((lv.w.array() * e.array()).matrix())) * w_q_;
            if (lv.posture) {
                if (pr.size() != n) throw std::invalid_argument("the posture's level needs the posture rate");
                g -= (posture_.array() * pr.array()).matrix();
            }
            if (!std::isfinite(g.dot(g) + H_.trace())) return py::make_tuple(false, nan);
            if (m_A == 0) {
                llt_.compute(H_);
                if (llt_.info() != Eigen::Success) return py::make_tuple(false, nan);
                x = llt_.solve(-g);
            } else {
                if (m_A > n) return py::make_tuple(false, nan);  // dependent holds: Python's SVD
                G_.noalias() = A_ * A_.transpose();
                llt_.compute(G_);
                if (llt_.info() != Eigen::Success) return py::make_tuple(false, nan);
                // Python keeps the holds as they are when LAPACK's estimate rcond(A A^T) > 10 HOLD_RTOL^2
                // = 1e-7 (with m max diag(G) for its 1-norm); here the same estimate, with a margin of 2
                // on the safe side, else Python decides (and may split the holds by an SVD)
                const double anorm = m_A * G_.diagonal().maxCoeff();
                const double rc = Eigen::internal::rcond_estimate_helper(anorm, llt_);
                if (!(rc > 2e-7)) return py::make_tuple(false, nan);
                K_.setZero(n + m_A, n + m_A);
                K_.topLeftCorner(n, n) = H_;
                K_.topRightCorner(n, m_A) = A_.transpose();
                K_.bottomLeftCorner(m_A, n) = A_;
                K_.bottomRightCorner(m_A, m_A).diagonal().setConstant(-KKT_REG);
                Eigen::VectorXd rhs(n + m_A);
                rhs << -g, b_;
                lu_.compute(K_);
                x = lu_.solve(rhs).head(n);
            }
            if (!x.allFinite()) return py::make_tuple(false, nan);
            slack = std::numeric_limits<double>::infinity();
            for (int i = 0; i < n; ++i) slack = std::min(slack, std::min(x(i) - l(i), u(i) - x(i)));
            if (!(slack >= -FEAS_TOL)) return py::make_tuple(false, slack);  // a bound: the QP, in Python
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
        }
        if (slack < 0.0) x = x.cwiseMax(l).cwiseMin(u);
        std::copy(x.data(), x.data() + n, x_out.mutable_data());
        return py::make_tuple(true, slack);
    }

  private:
    static constexpr double FEAS_TOL = 1e-9;   // solver/control/qp.py _FEAS_TOL
    static constexpr double KKT_REG = 1e-14;   // solver/control/qp.py _KKT_REG
    std::vector<Level> levels_;
    Eigen::VectorXd posture_, w_q_;
    double lm_;
    int nv_;
    Eigen::MatrixXd Je_, sJ_, H_, A_, G_, K_;
    Eigen::VectorXd b_;
    Eigen::LLT<Eigen::MatrixXd> llt_;
    Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
};

PYBIND11_MODULE(_tick, m) {
    m.doc() = "taskspec's compiled tick (see solver/native/src/tick.cpp)";
    m.attr("POSE") = static_cast<int>(POSE);
    m.attr("DISTANCE") = static_cast<int>(DISTANCE);
    m.attr("CYLINDRICAL") = static_cast<int>(CYLINDRICAL);
    m.attr("SPHERICAL") = static_cast<int>(SPHERICAL);
    m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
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
        .def("solve", &NativeHierarchy::solve);
}
