// Placeholder so the phantom library has a source until phantom.cpp lands.
namespace airtree::phantom { int placeholder_ = 0; }
