a: &x {v_max: 1}
search: *x
search: 2
