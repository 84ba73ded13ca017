"""Training presets, one YAML per paper run (task x method); installed as package data (warp_quad.configs).
warp_quad.learn.presets finds them in a checkout and in an installed wheel."""
