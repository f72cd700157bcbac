# owned by the frontend work; see DESIGN.md section 2
