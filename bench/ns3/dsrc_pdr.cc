// The ns-3 peer of `v2x link characterize --contenders N` (issue 17): one
// transmitter at the origin broadcasting a WSM every 100 ms, passive
// receivers due north of it at each distance, and N contenders placed
// uniformly (seeded) in a disc around the transmitter, each broadcasting the
// same WSM at 10 Hz from a random phase. Every frame is handed to the MAC up
// to 5 ms after its nominal time, as `characterize` does, so that the
// periodic senders drift against each other.
//
// The radio matches `[link]` with `model = "channel"` and its defaults:
// IEEE 802.11p OCB (Wifi80211pHelper + QosWaveMacHelper), 10 MHz,
// OfdmRate6MbpsBW10MHz for every frame (broadcasts included), AC_VO; the
// YansWifiChannel applies log-distance path loss (exponent 2.2, 47.86 dB at
// 1 m) then Nakagami fading (m 1.5 below 80 m, 0.75 beyond); 20 dBm; noise
// figure 5 dB (noise floor -99 dBm at 10 MHz); a frame must reach -94 dBm to
// be synchronised on; CCA on a PPDU -85 dBm, energy detect -65 dBm. What
// stays ns-3's own: preamble detection (4 us window, SNR threshold, no frame
// capture unless --frameCapture), the table-based error-rate model on the
// SINR chunks, EIFS after a failed reception, MAC queue limits.
//
// The receivers never transmit, so they do not disturb each other or the
// channel: one run measures every distance. Prints JSON on stdout.
//
// Written for this repository against the ns-3.37 API (Debian's ns3 /
// libns3-dev packages); see bench/ns3/compare.sh.

#include "ns3/core-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/propagation-module.h"
#include "ns3/wave-module.h"
#include "ns3/wifi-module.h"

#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace ns3;

namespace
{

struct Rx
{
    double distance = 0;
    uint32_t received = 0;
    Time busy = Seconds(0); // time not IDLE (CCA busy, RX, TX)
};

std::vector<Rx> g_rx;
std::map<Ptr<NetDevice>, size_t> g_rxIndex;
Mac48Address g_txAddress;
uint32_t g_txSent = 0;
uint32_t g_txOnAir = 0;
Time g_firstAirtime = Seconds(0);
std::map<uint64_t, Time> g_enqueued; // tx packet uid -> when handed to the MAC
std::vector<double> g_accessDelayMs;
uint64_t g_framesOnAir = 0;
Time g_measureEnd = Seconds(0);

const uint16_t kEtherTypeWsmp = 0x88DC;

bool
OnReceive(Ptr<NetDevice> dev, Ptr<const Packet>, uint16_t, const Address& from)
{
    if (Mac48Address::ConvertFrom(from) == g_txAddress)
    {
        auto it = g_rxIndex.find(dev);
        if (it != g_rxIndex.end())
        {
            g_rx[it->second].received++;
        }
    }
    return true;
}

void
OnState(size_t i, Time start, Time duration, WifiPhyState state)
{
    if (state == WifiPhyState::IDLE || start >= g_measureEnd)
    {
        return;
    }
    Time end = std::min(start + duration, g_measureEnd);
    g_rx[i].busy += end - start;
}

void
OnTxPhyBegin(Ptr<const Packet> p, double)
{
    g_txOnAir++;
    auto it = g_enqueued.find(p->GetUid());
    if (it != g_enqueued.end())
    {
        g_accessDelayMs.push_back((Simulator::Now() - it->second).GetSeconds() * 1e3);
        g_enqueued.erase(it);
    }
}

void
OnAnyPhyTx(WifiConstPsduMap psdus, WifiTxVector txVector, double)
{
    g_framesOnAir++;
    if (g_firstAirtime.IsZero())
    {
        g_firstAirtime = WifiPhy::CalculateTxDuration(psdus, txVector, WIFI_PHY_BAND_5GHZ);
        // ns-3.37's OfdmPhy::GetPayloadDuration counts 4 us symbols whatever the
        // width, so a 10 MHz payload is rounded to 4 us, not 8 us (228 us, not
        // 232 us, for a 138-octet PSDU at 6 Mb/s).
        std::cerr << "first frame: PSDU " << psdus.begin()->second->GetSize() << " octets, "
                  << txVector.GetMode().GetUniqueName() << ", " << txVector.GetChannelWidth()
                  << " MHz, " << g_firstAirtime.GetMicroSeconds() << " us on air" << std::endl;
    }
}

void
SendOne(Ptr<NetDevice> dev, uint32_t octets, bool isTx)
{
    Ptr<Packet> p = Create<Packet>(octets);
    // User priority 7 -> TID 7 -> AC_VO (QosUtilsGetTidForPacket reads it).
    SocketPriorityTag prio;
    prio.SetPriority(7);
    p->AddPacketTag(prio);
    if (isTx)
    {
        g_txSent++;
        g_enqueued[p->GetUid()] = Simulator::Now();
    }
    dev->Send(p, Mac48Address::GetBroadcast(), kEtherTypeWsmp);
}

std::vector<double>
ParseList(const std::string& s)
{
    std::vector<double> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, ','))
    {
        if (!item.empty())
        {
            out.push_back(std::stod(item));
        }
    }
    return out;
}

} // namespace

int
main(int argc, char* argv[])
{
    std::string distances = "50,100,200,300,400,500,600,700,800,900";
    uint32_t contenders = 0;
    double radius = 823.1;
    double duration = 10.0; // s of traffic; the pair sends duration / interval frames
    uint32_t octets = 100;
    uint32_t seed = 1;
    uint32_t run = 1;
    double txPower = 20.0;
    double exponent = 2.2;
    double referenceLoss = 47.86;
    double noiseFigure = 5.0;
    double sensitivity = -94.0;       // preamble detection MinimumRssi
    double interferenceFloor = -110.0; // YansWifiChannel ignores weaker frames
    double preambleSnr = 4.0;         // ThresholdPreambleDetectionModel default
    double ccaSensitivity = -85.0;
    double ccaEd = -65.0;
    bool fading = true;
    bool frameCapture = false;
    std::string errorModel = "ns3::TableBasedErrorRateModel";

    CommandLine cmd(__FILE__);
    cmd.AddValue("distances", "Receiver distances (m), comma separated", distances);
    cmd.AddValue("contenders", "Contending broadcasters", contenders);
    cmd.AddValue("radius", "Radius (m) of the contenders' disc around the transmitter", radius);
    cmd.AddValue("duration", "Seconds of traffic", duration);
    cmd.AddValue("octets", "WSM octets per frame", octets);
    cmd.AddValue("seed", "Seed of the geometry, phases and jitter (and ns-3's RngSeed)", seed);
    cmd.AddValue("run", "ns-3 RngRun", run);
    cmd.AddValue("txPower", "Transmit power (dBm)", txPower);
    cmd.AddValue("exponent", "Log-distance path-loss exponent", exponent);
    cmd.AddValue("referenceLoss", "Path loss at 1 m (dB)", referenceLoss);
    cmd.AddValue("noiseFigure", "Receiver noise figure (dB)", noiseFigure);
    cmd.AddValue("sensitivity", "Weakest frame (dBm) a receiver synchronises on", sensitivity);
    cmd.AddValue("interferenceFloor",
                 "Frames weaker than this (dBm, 10 MHz) are not even interference",
                 interferenceFloor);
    cmd.AddValue("preambleSnr", "SNR (dB) preamble detection needs", preambleSnr);
    cmd.AddValue("ccaSensitivity", "CCA threshold on a PPDU (dBm)", ccaSensitivity);
    cmd.AddValue("ccaEd", "CCA energy-detect threshold (dBm)", ccaEd);
    cmd.AddValue("fading", "Nakagami fading on (1) or off (0)", fading);
    cmd.AddValue("frameCapture", "Use SimpleFrameCaptureModel (default: none)", frameCapture);
    cmd.AddValue("errorModel", "Error-rate model TypeId", errorModel);
    cmd.Parse(argc, argv);

    RngSeedManager::SetSeed(seed);
    RngSeedManager::SetRun(run);
    std::mt19937_64 rng(0x6e73332d70656572ULL ^ seed);
    std::uniform_real_distribution<double> unif(0.0, 1.0);

    std::vector<double> ds = ParseList(distances);
    g_rx.resize(ds.size());
    for (size_t i = 0; i < ds.size(); ++i)
    {
        g_rx[i].distance = ds[i];
    }

    // Node 0: the transmitter; then the receivers; then the contenders.
    NodeContainer nodes;
    nodes.Create(1 + ds.size() + contenders);
    Ptr<ListPositionAllocator> pos = CreateObject<ListPositionAllocator>();
    pos->Add(Vector(0, 0, 0));
    for (double d : ds)
    {
        pos->Add(Vector(0, d, 0));
    }
    for (uint32_t k = 0; k < contenders; ++k)
    {
        double r = radius * std::sqrt(unif(rng));
        double a = 2 * M_PI * unif(rng);
        pos->Add(Vector(r * std::cos(a), r * std::sin(a), 0));
    }
    MobilityHelper mobility;
    mobility.SetPositionAllocator(pos);
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel");
    mobility.Install(nodes);

    YansWifiChannelHelper channel;
    channel.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
    channel.AddPropagationLoss("ns3::LogDistancePropagationLossModel",
                               "Exponent",
                               DoubleValue(exponent),
                               "ReferenceDistance",
                               DoubleValue(1.0),
                               "ReferenceLoss",
                               DoubleValue(referenceLoss));
    if (fading)
    {
        channel.AddPropagationLoss("ns3::NakagamiPropagationLossModel",
                                   "Distance1",
                                   DoubleValue(80.0),
                                   "Distance2",
                                   DoubleValue(200.0),
                                   "m0",
                                   DoubleValue(1.5),
                                   "m1",
                                   DoubleValue(0.75),
                                   "m2",
                                   DoubleValue(0.75));
    }

    YansWifiPhyHelper phy;
    phy.SetChannel(channel.Create());
    phy.Set("TxPowerStart", DoubleValue(txPower));
    phy.Set("TxPowerEnd", DoubleValue(txPower));
    phy.Set("TxPowerLevels", UintegerValue(1));
    phy.Set("RxNoiseFigure", DoubleValue(noiseFigure));
    // YansWifiChannel drops a frame below RxSensitivity + 10 log10(width / 20)
    // before it even counts as interference: -3 dB at 10 MHz.
    phy.Set("RxSensitivity", DoubleValue(interferenceFloor + 3.0103));
    phy.Set("CcaSensitivity", DoubleValue(ccaSensitivity));
    phy.Set("CcaEdThreshold", DoubleValue(ccaEd));
    phy.SetErrorRateModel(errorModel);
    phy.SetPreambleDetectionModel("ns3::ThresholdPreambleDetectionModel",
                                  "Threshold",
                                  DoubleValue(preambleSnr),
                                  "MinimumRssi",
                                  DoubleValue(sensitivity));
    if (frameCapture)
    {
        phy.SetFrameCaptureModel("ns3::SimpleFrameCaptureModel");
    }

    QosWaveMacHelper mac = QosWaveMacHelper::Default();
    Wifi80211pHelper wifi = Wifi80211pHelper::Default();
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode",
                                 StringValue("OfdmRate6MbpsBW10MHz"),
                                 "ControlMode",
                                 StringValue("OfdmRate6MbpsBW10MHz"),
                                 "NonUnicastMode",
                                 StringValue("OfdmRate6MbpsBW10MHz"));
    NetDeviceContainer devices = wifi.Install(phy, mac, nodes);
    wifi.AssignStreams(devices, 1000);

    Ptr<NetDevice> txDev = devices.Get(0);
    g_txAddress = Mac48Address::ConvertFrom(txDev->GetAddress());
    for (uint32_t n = 0; n < devices.GetN(); ++n)
    {
        Ptr<WifiNetDevice> w = DynamicCast<WifiNetDevice>(devices.Get(n));
        w->GetPhy()->TraceConnectWithoutContext("PhyTxPsduBegin", MakeCallback(&OnAnyPhyTx));
        w->SetReceiveCallback(MakeCallback(&OnReceive));
    }
    for (size_t i = 0; i < ds.size(); ++i)
    {
        Ptr<WifiNetDevice> w = DynamicCast<WifiNetDevice>(devices.Get(1 + i));
        g_rxIndex[w] = i;
        w->GetPhy()->GetState()->TraceConnectWithoutContext("State",
                                                            MakeBoundCallback(&OnState, i));
    }
    DynamicCast<WifiNetDevice>(txDev)->GetPhy()->TraceConnectWithoutContext(
        "PhyTxBegin",
        MakeCallback(&OnTxPhyBegin));

    // Traffic: nominal period 100 ms, each frame up to 5 ms late at random.
    const double start = 0.1; // after the devices settled
    const double period = 0.1;
    const double jitter = 0.005;
    uint32_t packets = static_cast<uint32_t>(std::llround(duration / period));
    for (uint32_t s = 0; s < packets; ++s)
    {
        double t = start + s * period + jitter * unif(rng);
        Simulator::Schedule(Seconds(t), &SendOne, txDev, octets, true);
    }
    for (uint32_t k = 0; k < contenders; ++k)
    {
        Ptr<NetDevice> dev = devices.Get(1 + ds.size() + k);
        double phase = period * unif(rng);
        for (double t = phase; t < duration; t += period)
        {
            Simulator::Schedule(Seconds(start + t + jitter * unif(rng)), &SendOne, dev, octets,
                                false);
        }
    }
    g_measureEnd = Seconds(start + duration);
    Simulator::Stop(Seconds(start + duration + 0.05));

    auto wall0 = std::chrono::steady_clock::now();
    Simulator::Run();
    auto wall1 = std::chrono::steady_clock::now();
    Simulator::Destroy();
    double wall = std::chrono::duration<double>(wall1 - wall0).count();

    double delayMean = 0;
    for (double d : g_accessDelayMs)
    {
        delayMean += d;
    }
    if (!g_accessDelayMs.empty())
    {
        delayMean /= g_accessDelayMs.size();
    }

    std::cout << std::setprecision(6);
    std::cout << "{\n  \"ns3_version\": \"3.37\",\n";
    std::cout << "  \"contenders\": " << contenders << ",\n  \"radius_m\": " << radius
              << ",\n  \"duration_s\": " << duration << ",\n  \"octets\": " << octets
              << ",\n  \"seed\": " << seed << ",\n  \"run\": " << run
              << ",\n  \"fading\": " << (fading ? "true" : "false")
              << ",\n  \"frame_capture\": " << (frameCapture ? "true" : "false")
              << ",\n  \"error_model\": \"" << errorModel << "\""
              << ",\n  \"airtime_us\": " << g_firstAirtime.GetMicroSeconds()
              << ",\n  \"tx_sent\": " << g_txSent << ",\n  \"tx_on_air\": " << g_txOnAir
              << ",\n  \"frames_on_air\": " << g_framesOnAir
              << ",\n  \"tx_access_delay_ms\": " << delayMean << ",\n  \"wall_s\": " << wall
              << ",\n  \"rows\": [\n";
    for (size_t i = 0; i < g_rx.size(); ++i)
    {
        const Rx& r = g_rx[i];
        double pdr = g_txSent ? double(r.received) / g_txSent : 0.0;
        std::cout << "    {\"distance_m\": " << r.distance << ", \"sent\": " << g_txSent
                  << ", \"delivered\": " << r.received << ", \"pdr\": " << pdr
                  << ", \"busy_ratio\": " << r.busy.GetSeconds() / (start + duration) << "}"
                  << (i + 1 < g_rx.size() ? "," : "") << "\n";
    }
    std::cout << "  ]\n}\n";
    return 0;
}
