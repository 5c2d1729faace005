"""The symbolic layer: descriptions -> CasADi SX expressions. The only layer (with codegen) that builds SX."""
