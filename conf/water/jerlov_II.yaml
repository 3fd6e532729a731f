# Water type 'jerlov_II': open ocean, intermediate (oceanic type II).
#
# beta (1/m): the diffuse attenuation coefficient K_d of Jerlov water type II at the
# wavelengths R 600 nm, G 525 nm, B 475 nm, from N. G. Jerlov, "Marine Optics", 2nd ed.,
# Elsevier 1976, Table XXVII (units converted from 1/100 m to 1/m; column "II" of the table). These
# K_d spectra are the reference spectra that define the Jerlov types, to which Solonenko &
# Mobley, "Inherent optical properties of Jerlov water types", Appl. Opt. 54(17):5392, 2015, fit
# consistent absorption/scattering coefficients. One wavelength per channel approximates the
# sensor-integrated (wideband) coefficient, and using K_d for the image model (rather than the
# beam attenuation c = a + b, which is larger) is the usual choice in underwater image
# synthesis; Akkaynak & Treibitz (CVPR 2017; CVPR 2018 revised model) show both are
# approximations whose effective value depends on sensor, range and scene.
#
# veiling_light A (R, G, B in [0, 1]): ASSUMPTION, not a measurement. Rule used for every preset:
# A_c = 0.7 * exp(-beta_c * z_ref) / max_c exp(-beta_c * z_ref) with z_ref = 5 m, i.e. the colour of
# daylight after 5 m of this water, the brightest channel scaled to 0.7.
name: jerlov_II
jerlov_type: "II"
wavelengths_nm: [600, 525, 475]
beta: [0.260, 0.076, 0.062]
veiling_light: [0.260, 0.653, 0.700]
source: "beta: Jerlov 1976 Marine Optics Table XXVII, K_d at 600/525/475 nm (type II); the reference K_d of Solonenko & Mobley 2015 Appl. Opt. 54:5392. veiling_light: assumption (daylight colour after 5 m of this water, max 0.7)."
