search:
  kino_jss:
    tau: -0.5
