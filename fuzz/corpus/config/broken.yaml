search: {v_max: 3.0
map: [
