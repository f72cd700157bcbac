# owned by the estimator work; see DESIGN.md section 2
