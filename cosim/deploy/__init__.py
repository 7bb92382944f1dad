"""Multi-process deployment over zenoh: a coordinator and agent processes.

* :mod:`cosim.deploy.schedule`: the windows, as long as causality allows;
* :mod:`cosim.deploy.sync`: the agent processes' transport, conservative windows;
* :mod:`cosim.deploy.peers`: the other processes' batches, as one process gathers them;
* :mod:`cosim.deploy.agent`: an agent process (``cosim agent``);
* :mod:`cosim.deploy.coordinator`: the coordinator (``cosim coordinator``);
* :mod:`cosim.deploy.merge`: the processes' results into one run's result;
* :mod:`cosim.deploy.launch`: a coordinator and P local agent processes (``cosim deploy``),
  forked from a warm parent (:mod:`cosim.deploy.zygote`);
* :mod:`cosim.deploy.protocol`: control messages and the results envelope.

Every message is authenticated with the run's secret (:mod:`cosim.net.auth`). cosim/docs/deployment.md
describes the protocol and how to deploy, cosim/docs/wire.md the wire format and the
threat model.
"""
