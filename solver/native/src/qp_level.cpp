// See qp_level.hpp. The settings are solver/control/qp.py's PIQP_PRIMARY and PIQP_RETRY, and a
// result is accepted as QPBackend._solve_piqp accepts it: solved, or stalled at the iteration limit
// with primal and dual residuals below 1e-6; and finite.
#include "qp_level.hpp"

#include <cmath>
#include <exception>

#ifdef TASKSPEC_PIQP_VERSION
#include "piqp/piqp.hpp"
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

}  // namespace

QPOutcome solve_qp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
                   const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
                   const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
                   Eigen::VectorXd& x) {
    if (attempt(PRIMARY, H, g, A, b, C, l, u, lb, ub, x)) return QPOutcome::SOLVED;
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

}  // namespace taskspec
