"""`cosim bench`: the runner (`runner`) and its providers, one module a part of the project
(`lever`, `powertrain`, `aircraft`, `bus`, `mission`, `experiment`, `web`). The cores' figures are
measured from here, so no core imports the bench."""
