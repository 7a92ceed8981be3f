#pragma once
// GoogleTest assertions on sed::Status: the expression is evaluated once and, when it is not OK,
// the failure prints the expression and the status (code and message), which is what a reader of
// a failed daemon or client test needs first.

#include <gtest/gtest.h>

#include "sedmon/status.h"

#define SED_STATUS_ASSERTION_(expr, fail)                                     \
  do {                                                                        \
    const ::sed::Status sed_status_ = (expr);                                 \
    if (!sed_status_.ok()) fail() << #expr << ": " << sed_status_.ToString(); \
  } while (0)

// ASSERT_OK returns from the test (like ASSERT_TRUE); EXPECT_OK goes on.
#define ASSERT_OK(expr) SED_STATUS_ASSERTION_(expr, FAIL)
#define EXPECT_OK(expr) SED_STATUS_ASSERTION_(expr, ADD_FAILURE)
