# Every histogram of one cleaning run (the thesis's Figures 5.2-5.4 as data).
std_msgs/Header header
uint32 windows       # number of windows the histograms count
demoreel_msgs/Histogram[] histograms
