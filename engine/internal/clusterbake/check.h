// Checks for programming errors (not for bad input: that is a Status). A failed check prints
// both operands and aborts. CB_DCHECK* compile away in release builds; use them on hot paths.
#pragma once

#include <sstream>
#include <string>

namespace clusterbake::detail {

[[noreturn]] void check_failed(const char* file, int line, const std::string& what);

template <typename A, typename B>
std::string format_comparison(const char* expr, const A& a, const B& b) {
    std::ostringstream out;
    out << expr << " (" << a << " vs " << b << ")";
    return out.str();
}

}  // namespace clusterbake::detail

#define CB_CHECK(cond)                                                        \
    do {                                                                      \
        if (!(cond)) ::clusterbake::detail::check_failed(__FILE__, __LINE__, #cond); \
    } while (false)

#define CB_CHECK_OP(a, op, b)                                                          \
    do {                                                                               \
        const auto& cb_check_a_ = (a);                                                 \
        const auto& cb_check_b_ = (b);                                                 \
        if (!(cb_check_a_ op cb_check_b_))                                             \
            ::clusterbake::detail::check_failed(                                       \
                __FILE__, __LINE__,                                                    \
                ::clusterbake::detail::format_comparison(#a " " #op " " #b, cb_check_a_, \
                                                         cb_check_b_));                \
    } while (false)

#define CB_CHECK_EQ(a, b) CB_CHECK_OP(a, ==, b)
#define CB_CHECK_NE(a, b) CB_CHECK_OP(a, !=, b)
#define CB_CHECK_LT(a, b) CB_CHECK_OP(a, <, b)
#define CB_CHECK_LE(a, b) CB_CHECK_OP(a, <=, b)
#define CB_CHECK_GT(a, b) CB_CHECK_OP(a, >, b)
#define CB_CHECK_GE(a, b) CB_CHECK_OP(a, >=, b)

#ifdef NDEBUG
#define CB_DCHECK(cond) ((void)0)
#define CB_DCHECK_LT(a, b) ((void)0)
#define CB_DCHECK_LE(a, b) ((void)0)
#else
#define CB_DCHECK(cond) CB_CHECK(cond)
#define CB_DCHECK_LT(a, b) CB_CHECK_LT(a, b)
#define CB_DCHECK_LE(a, b) CB_CHECK_LE(a, b)
#endif
