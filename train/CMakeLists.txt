# train/: the researcher's side, a folder per target (docs/architecture.md):
#   corpus  reading a corpus (OpenFace or Py-Feat, openSMILE, robot CSVs, ELAN), labels, dialogue,
#           corpus statistics: no LibTorch, no OpenCV, so that sed_replay and bench_ingest carry
#           neither
#   synth   the synthetic UE-HRI-shaped corpus (sed_base only)
#   eval    windows and normalisation into tensors, the evaluation protocol, fit, sweeps,
#           metrics, pictures; never the daemon (sed_server)
#   cli     train_sed's command line (no LibTorch header)
foreach(folder corpus synth eval cli)
  add_subdirectory(${folder})
endforeach()
