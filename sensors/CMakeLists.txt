# owned by the sensors work; see DESIGN.md section 2
