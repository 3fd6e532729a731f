# Water type 'none': no water effect (beta = 0, t = 1 everywhere, the clean render).
# For ablations and debugging; not a measurement of anything.
name: none
jerlov_type: ""
wavelengths_nm: [600, 525, 475]
beta: [0.0, 0.0, 0.0]
veiling_light: [0.0, 0.0, 0.0]
source: "none: no attenuation (ablation preset)"
