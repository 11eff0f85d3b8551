// One priority level's QP in native code: DAQP (a dual active-set solver, C, from its sdist), and
// where it fails piqp's dense solver (C++, header-only, from its sdist) with the settings of
// solver/control/qp.py, as the Python path's QPBackend tries piqp and then DAQP.
//
//     minimise    1/2 x^T H x + g^T x
//     subject to  A x = b,  l <= C x <= u,  lb <= x <= ub
//
// Kept in a translation unit of its own (qp_level.cpp, no Pinocchio headers): it compiles beside
// tick.cpp in parallel, and tick.cpp needs only this declaration.
#pragma once

#include <Eigen/Core>

namespace taskspec {

// How a level's QP went: SOLVED by the first solver (DAQP; piqp with PIQP_PRIMARY where the extension
// has no DAQP), SOLVED_ON_RETRY by a second try (piqp, then piqp with PIQP_RETRY: Flag.RETRY), FAILED
// by all, UNAVAILABLE: built with neither.
enum class QPOutcome { SOLVED = 0, SOLVED_ON_RETRY = 1, FAILED = 2, UNAVAILABLE = 3 };

// Solve; x is written on SOLVED / SOLVED_ON_RETRY. A, C may have zero rows (then b, l, u are not
// read).
QPOutcome solve_qp(const Eigen::MatrixXd& H, const Eigen::VectorXd& g, const Eigen::MatrixXd& A,
                   const Eigen::VectorXd& b, const Eigen::MatrixXd& C, const Eigen::VectorXd& l,
                   const Eigen::VectorXd& u, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
                   Eigen::VectorXd& x);

// The piqp and DAQP versions compiled in ("" without one).
const char* piqp_version();
const char* daqp_version();

}  // namespace taskspec
