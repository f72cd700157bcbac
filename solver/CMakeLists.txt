# owned by the solver work; see DESIGN.md section 2
