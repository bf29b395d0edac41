# One more run, in a file of its own: adding an experiment is one entry.
format: dob_experiments/1
parameter_files:
  paper: package://dob_controller/config/paper_dob.yaml
runs:
  - name: extra_link_sine
    figure: null
    profile: optimal
    rate_hz: 500.0
    duration: 3.0
    controller_params: [paper]
    reference: {'*': {type: hold, offset: 0.0}}
    disturbance: {side: link, terms: [{joint: '*', type: sinusoid, amplitude: 1.0,
                                       frequency: 3.0}]}
    metrics: [{type: amplitude, frequency: 3.0}]
