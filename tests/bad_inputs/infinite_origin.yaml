image: tiny.pgm
resolution: 0.05
origin: [.inf, 0.0, 0.0]
