//! Integration tests of zing3d-eval (one test binary).

mod real_data;
