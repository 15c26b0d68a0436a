# plant/ph_reactor: Hall–Seborg pH neutralisation reactor, integrated with SUNDIALS CVODE.
# CVODE is linked privately and its headers are used only in ph_reactor.cpp.
issmpc_add_plugin(plant ph_reactor
  SOURCES ph_reactor.cpp
  LIBRARIES SUNDIALS::cvode SUNDIALS::nvecserial)
target_compile_options(issmpc_plugin_plant_ph_reactor PRIVATE -Wall -Wextra)
