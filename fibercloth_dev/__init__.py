"""FiberCloth's development package (not in the extension zip): what the scripts, the
tests and the benchmarks share - the reference renderer, the scripts' command-line
contract and look options, pictures and render helpers, the demo's garment scenes,
test meshes and the extension's zip builder. It may import ``fibercloth_addon``; the
add-on never imports it."""
