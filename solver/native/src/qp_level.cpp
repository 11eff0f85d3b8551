// See qp_level.hpp. DAQP with its default settings (its result accepted at exit flag 1, optimal);
// piqp with solver/control/qp.py's PIQP_PRIMARY and PIQP_RETRY, a result accepted as
// QPBackend._solve_piqp accepts it: solved, or stalled at the iteration limit with primal and dual
// residuals below 1e-6; and finite.
#include "qp_level.hpp"

#include <cmath>
#include <exception>
#include <vector>

#ifdef TASKSPEC_PIQP_VERSION
#include "piqp/piqp.hpp"
#endif
#ifdef TASKSPEC_DAQP_VERSION
extern "C" {
#include "api.h"
}
#endif

namespace taskspec {

#ifdef TASKSPEC_PIQP_VERSION
namespace {

struct Settings {
    double eps_abs, eps_rel;
    int max_iter;
    double reg_lower_limit;  // <= 0: piqp's default
};
constexpr Settings PRIMARY{1e-8, 1e-9, 200, 0.0};   // qp.py PIQP_PRIMARY
constexpr Settings RETRY{1e-7, 1e-8, 1000, 1e-9};   // qp.py PIQP_RETRY

bool attempt(const Settings& st, const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
             const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
             const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub, Eigen::VectorXd& x) {
    piqp::DenseSolver<double> s;
    s.settings().verbose = false;
    s.settings().eps_abs = st.eps_abs;
    s.settings().eps_rel = st.eps_rel;
    s.settings().max_iter = st.max_iter;
    if (st.reg_lower_limit > 0) s.settings().reg_lower_limit = st.reg_lower_limit;
    const bool has_A = A.rows() > 0, has_C = C.rows() > 0;
    piqp::Status status;
    try {
        using piqp::nullopt;
        if (has_A && has_C)
            s.setup(H, g, A, b, C, l, u, lb, ub);
        else if (has_A)
            s.setup(H, g, A, b, nullopt, nullopt, nullopt, lb, ub);
        else if (has_C)
            s.setup(H, g, nullopt, nullopt, C, l, u, lb, ub);
        else
            s.setup(H, g, nullopt, nullopt, nullopt, nullopt, nullopt, lb, ub);
        status = s.solve();
    } catch (const std::exception&) {
        return false;
    }
    if (status != piqp::PIQP_SOLVED) {
        const auto& info = s.result().info;
        if (status != piqp::PIQP_MAX_ITER_REACHED || !(info.primal_res < 1e-6 && info.dual_res < 1e-6)) return false;
    }
    x = s.result().x;
    return x.allFinite();
}

#ifdef TASKSPEC_DAQP_VERSION
// DAQP (a dual active-set method, C): min 1/2 x^T H x + f^T x s.t. blower <= [I; A] x <= bupper, the first
// n rows the bounds; the equality rows held active and immutable (sense 5). Infinite bounds as DAQP_INF.
// True, with x, if DAQP reports the optimum (exit flag 1).
bool attempt_daqp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
                  const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
                  const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub, Eigen::VectorXd& x) {
    const int n = static_cast<int>(H.rows()), mA = static_cast<int>(A.rows()), mC = static_cast<int>(C.rows());
    const int m = n + mA + mC;
    using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    RowMatrix Hr = H, Ar(mA + mC, n);
    if (mA) Ar.topRows(mA) = A;
    if (mC) Ar.bottomRows(mC) = C;
    Eigen::VectorXd f = g, lo(m), hi(m);
    lo << lb, b, l;
    hi << ub, b, u;
    lo = lo.cwiseMax(-DAQP_INF);
    hi = hi.cwiseMin(DAQP_INF);
    std::vector<int> sense(m, 0);
    for (int i = n; i < n + mA; ++i) sense[i] = DAQP_ACTIVE + DAQP_IMMUTABLE;
    std::vector<double> xs(n), lam(m);
    DAQPProblem qp = {n, m, n, Hr.data(), f.data(), Ar.data(), hi.data(), lo.data(), sense.data(), nullptr, 0, 0};
    DAQPSettings settings;
    daqp_default_settings(&settings);
    DAQPResult res;
    res.x = xs.data();
    res.lam = lam.data();
    daqp_quadprog(&res, &qp, &settings);
    if (res.exitflag != 1) return false;
    x = Eigen::Map<Eigen::VectorXd>(xs.data(), n);
    return x.allFinite();
}
#endif

}  // namespace

QPOutcome solve_qp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
                   const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
                   const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
                   Eigen::VectorXd& x) {
    bool first = true;
#ifdef TASKSPEC_DAQP_VERSION
    if (attempt_daqp(H, g, A, b, C, l, u, lb, ub, x)) return QPOutcome::SOLVED;
    first = false;
#endif
    if (attempt(PRIMARY, H, g, A, b, C, l, u, lb, ub, x)) return first ? QPOutcome::SOLVED : QPOutcome::SOLVED_ON_RETRY;
    if (attempt(RETRY, H, g, A, b, C, l, u, lb, ub, x)) return QPOutcome::SOLVED_ON_RETRY;
    return QPOutcome::FAILED;
}

const char* piqp_version() { return TASKSPEC_PIQP_VERSION; }

#else

QPOutcome solve_qp(const Eigen::MatrixXd&, const Eigen::VectorXd&, const Eigen::MatrixXd&, const Eigen::VectorXd&,
                   const Eigen::MatrixXd&, const Eigen::VectorXd&, const Eigen::VectorXd&, const Eigen::VectorXd&,
                   const Eigen::VectorXd&, Eigen::VectorXd&) {
    return QPOutcome::UNAVAILABLE;
}

const char* piqp_version() { return ""; }

#endif

#ifdef TASKSPEC_DAQP_VERSION
const char* daqp_version() { return TASKSPEC_DAQP_VERSION; }
#else
const char* daqp_version() { return ""; }
#endif

}  // namespace taskspec
